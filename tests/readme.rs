//! The README's Rust example is `examples/quickstart.rs` (which `cargo test` builds and the
//! test command runs): its imports and its statements, whitespace aside, in that order.

fn squeeze(text: &str) -> String {
    text.chars().filter(|c| !c.is_whitespace()).collect()
}

#[test]
fn the_readmes_rust_example_is_the_quickstart_example() {
    let readme = include_str!("../README.md");
    let start = readme
        .find("```rust\n")
        .expect("a Rust block in the README")
        + 8;
    let block = &readme[start..start + readme[start..].find("```").unwrap()];
    let example = squeeze(include_str!("../examples/quickstart.rs"));
    let (imports, body): (Vec<&str>, Vec<&str>) =
        block.lines().partition(|l| l.starts_with("use "));
    let (imports, body) = (squeeze(&imports.join("\n")), squeeze(&body.join("\n")));
    assert!(!body.is_empty());
    let at = example
        .find(&imports)
        .expect("the README's imports in examples/quickstart.rs");
    assert!(
        example[at..].contains(&body),
        "the README's statements are not those of examples/quickstart.rs"
    );
}
