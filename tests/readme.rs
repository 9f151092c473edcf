//! Every Rust block of the README and the book is an example that `cargo test` builds and
//! the test command runs: the README's is `examples/quickstart.rs`, the book's
//! (docs/src/rust.md) `examples/solver.rs`; each block's imports and statements, whitespace
//! aside, in that order.

fn squeeze(text: &str) -> String {
    text.chars().filter(|c| !c.is_whitespace()).collect()
}

fn rust_blocks(page: &str) -> Vec<&str> {
    page.split("```rust\n")
        .skip(1)
        .map(|rest| &rest[..rest.find("```").expect("a closed block")])
        .collect()
}

fn assert_is_example(block: &str, example: &str, name: &str) {
    let example = squeeze(example);
    let (imports, body): (Vec<&str>, Vec<&str>) =
        block.lines().partition(|l| l.starts_with("use "));
    let (imports, body) = (squeeze(&imports.join("\n")), squeeze(&body.join("\n")));
    assert!(!body.is_empty(), "{name}: an empty block");
    let at = example
        .find(&imports)
        .unwrap_or_else(|| panic!("{name}: the block's imports are not the example's"));
    assert!(
        example[at..].contains(&body),
        "{name}: the block's statements are not the example's"
    );
}

#[test]
fn each_rust_block_is_its_example() {
    for (page, text, example) in [
        (
            "README.md",
            include_str!("../README.md"),
            include_str!("../examples/quickstart.rs"),
        ),
        (
            "docs/src/rust.md",
            include_str!("../docs/src/rust.md"),
            include_str!("../examples/solver.rs"),
        ),
    ] {
        let blocks = rust_blocks(text);
        assert_eq!(blocks.len(), 1, "{page}: one Rust block");
        assert_is_example(blocks[0], example, page);
    }
}

#[test]
fn no_other_page_of_the_book_has_a_rust_block() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/src");
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.file_name().is_some_and(|n| n != "rust.md")
            && path.extension().is_some_and(|e| e == "md")
        {
            let text = std::fs::read_to_string(&path).unwrap();
            assert!(
                rust_blocks(&text).is_empty(),
                "{}: a Rust block no test runs",
                path.display()
            );
        }
    }
}
