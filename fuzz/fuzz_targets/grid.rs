//! A sweep grid (`--grid`): an error or a grid whose points all have coordinates, an owner and
//! a parent chain that ends at the root.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(g) = dexplore::explore::sweep::Grid::parse(text) else { return };
    let n = g.len();
    assert!(n >= 1 && n <= dexplore::explore::sweep::MAX_POINTS);
    for p in [0, n / 2, n - 1] {
        assert_eq!(g.id(&g.coords(p)), p);
        let _ = g.owner(p, 3);
        let (mut q, mut depth) = (Some(p), 0);
        while let Some(x) = q {
            q = g.parent(x);
            depth += 1;
            assert!(depth <= n, "the parent chain of {p} does not end");
        }
    }
});
