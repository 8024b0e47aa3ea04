//! The case keys table (placeholder).
pub fn markdown_table() -> String {
    String::new()
}
