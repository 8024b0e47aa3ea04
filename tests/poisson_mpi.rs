//! Poisson smoke test through the safe PETSc layer (CG + BoomerAMG, rtol 1e-10), on 1 and 2 ranks.
//! The exact solution is prod sin(pi x); the second-order finite-difference error must stay under twice its
//! leading truncation term, 2 D pi^2 h^2 / 12, and the answer must not depend on the number of ranks.
mod common;

fn parse(out: &str) -> Vec<(usize, usize, f64, f64)> {
    out.lines()
        .filter(|l| l.starts_with("poisson "))
        .map(|l| {
            let field = |k: &str| -> String {
                l.split_whitespace()
                    .find_map(|w| w.strip_prefix(&format!("{k}=")).map(str::to_string))
                    .unwrap_or_else(|| panic!("no {k} in {l}"))
            };
            let dim = l
                .split_whitespace()
                .nth(1)
                .unwrap()
                .trim_end_matches('D')
                .parse()
                .unwrap();
            (
                dim,
                field("iterations").parse().unwrap(),
                field("max_error").parse().unwrap(),
                field("bound").parse().unwrap(),
            )
        })
        .collect()
}

#[test]
fn poisson_cg_boomeramg_on_one_and_two_ranks() {
    let mut results = Vec::new();
    for np in [0, 2] {
        let out = common::run(np, &["selftest", "--n", "64"], 300);
        let t = common::text(&out);
        assert!(out.status.success(), "selftest failed on {np} ranks:\n{t}");
        let r = parse(&t);
        assert_eq!(r.len(), 2, "expected 2D and 3D lines:\n{t}");
        for (dim, its, err, bound) in &r {
            println!("np={np} {dim}D: {its} iterations, max error {err:.3e} (bound {bound:.3e})");
            assert!(err < bound, "{dim}D error {err} above bound {bound}");
            assert!(*its > 0 && *its <= 30, "{dim}D took {its} iterations");
        }
        results.push(r);
    }
    // Same discretisation, so the error is the same to solver tolerance whatever the number of ranks.
    for (a, b) in results[0].iter().zip(&results[1]) {
        let (e1, e2) = (a.2, b.2);
        assert!(
            (e1 - e2).abs() < 1e-6 * e1.max(1e-12) + 1e-9,
            "np=1 {e1} vs np=2 {e2}"
        );
    }
}
