//! Plain-text tables for the listing commands: columns padded to their widest cell.

/// Formats `rows` (the first is the header) as left-aligned columns separated by two spaces.
pub fn format(rows: &[Vec<String>]) -> String {
    let columns = rows.iter().map(Vec::len).max().unwrap_or(0);
    let widths: Vec<usize> = (0..columns)
        .map(|c| rows.iter().filter_map(|r| r.get(c)).map(|s| s.chars().count()).max().unwrap_or(0))
        .collect();
    let mut out = String::new();
    for row in rows {
        let cells: Vec<String> = row
            .iter()
            .enumerate()
            .map(|(i, cell)| if i + 1 == row.len() { cell.clone() } else { format!("{cell:<w$}", w = widths[i]) })
            .collect();
        out.push_str(cells.join("  ").trim_end());
        out.push('\n');
    }
    out
}

/// The first sentence of `text` (up to and including the first ". "), on one line.
pub fn first_sentence(text: &str) -> String {
    let one_line = text.split_whitespace().collect::<Vec<_>>().join(" ");
    match one_line.find(". ") {
        Some(i) => one_line[..=i].to_string(),
        None => one_line,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_align_and_sentences_end() {
        let rows = vec![vec!["A".to_string(), "B".into()], vec!["long".into(), "x".into()]];
        assert_eq!(format(&rows), "A     B\nlong  x\n");
        assert_eq!(first_sentence("Grasps it.\nUse when so. More."), "Grasps it.");
        assert_eq!(first_sentence("No stop"), "No stop");
    }
}
