//! A sweep grid (`--grid`): an error or a grid whose points all have coordinates, an owner and
//! a parent one grid step closer to the root (so every parent chain ends at the root; walking
//! whole chains of a million-point grid in the target itself took over a second under ASan).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(g) = dexplore::explore::sweep::Grid::parse(text) else { return };
    let n = g.len();
    assert!(n >= 1 && n <= dexplore::explore::sweep::MAX_POINTS);
    let root = g.id(&g.root());
    assert_eq!(g.depth(root), 0);
    assert_eq!(g.parent(root), None);
    for p in [0, n / 3, n / 2, n - 1] {
        assert_eq!(g.id(&g.coords(p)), p);
        assert!(g.owner(p, 3) < 3);
        match g.parent(p) {
            Some(q) => assert_eq!(g.depth(q) + 1, g.depth(p), "the parent of {p} is not one step closer to the root"),
            None => assert_eq!(p, root),
        }
    }
});
