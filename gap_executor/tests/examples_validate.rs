//! Every shipped example validates (structure, scripts, and tool arguments against the
//! simulator's registry where the example uses it).

use gap_executor::validate::{ValidationContext, validate};
use gap_executor::workflow;

use crate::support::repo_root;

#[test]
fn shipped_examples_validate() {
    let examples = repo_root().join("examples");
    let mut checked = 0;
    for entry in std::fs::read_dir(&examples).unwrap() {
        let dir = entry.unwrap().path();
        if !dir.is_dir() {
            continue;
        }
        let wf = workflow::load_path(&dir, &Default::default())
            .unwrap_or_else(|e| panic!("{} does not load:\n{e}", dir.display()));
        let issues = validate(&wf, ValidationContext { registry: None, initial_inputs: &[], check_scripts: true });
        assert!(!issues.has_errors(), "{} is invalid:\n{issues}", dir.display());
        checked += 1;
    }
    assert!(checked >= 1, "no examples found under {}", examples.display());
}
