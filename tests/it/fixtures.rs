//! The project's own fixture clips are generated here; the committed files must match
//! (`OMG_BLESS=1` regenerates them).

use omg::io::bvh::{write, WriteOptions};

use super::util::{check_golden, root, tiny, walker};

#[test]
fn tiny_fixture_is_current() {
    let (s, c) = tiny();
    check_golden(
        &root().join("fixtures/tiny.bvh"),
        write(&s, &c, WriteOptions::default()).as_bytes(),
    );
}

#[test]
fn walker_fixture_is_current() {
    let (s, c) = walker();
    check_golden(
        &root().join("fixtures/walker.bvh"),
        write(&s, &c, WriteOptions::default()).as_bytes(),
    );
}
