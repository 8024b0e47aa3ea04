//! Operators on a distributed lattice equal the serial ones to 1e-12 of their scale, slab cuts included
//! (examples/operators_check.rs: 2D and 3D TC9 lattices, fresh ghosts, refreshed ghost values, and after
//! a rebalance; with a negative control that a too-narrow halo is detected).
mod common;

fn check(np: usize) {
    let out = common::run_example("operators_check", np, 180);
    let ok = format!("operators_check OK np={np}");
    assert!(
        out.lines().any(|l| l.trim() == ok),
        "no '{ok}' line:\n{out}"
    );
    println!("{out}");
}

#[test]
fn operators_distributed_np2() {
    check(2);
}

#[test]
fn operators_distributed_np3() {
    check(3);
}
