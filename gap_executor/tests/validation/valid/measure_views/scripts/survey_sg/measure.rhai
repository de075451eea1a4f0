// measure (script, spec §13): the apparent width, in pixels, of the object in one view.
fn run(ctx, inputs) {
    let cam = inputs.cameras[inputs.view];
    let width = if type_of(cam) == "map" && type_of(cam.bbox) == "map" { cam.bbox.x_max - cam.bbox.x_min } else { 0 };
    #{ view: inputs.view, width: width }
}
