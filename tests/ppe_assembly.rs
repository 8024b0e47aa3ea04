//! The PPE matrix kept across steps (split arrays, refilled in place while the pattern repeats) against
//! a new row-inserted matrix every step (`-mps_ppe_assembly insert`) and coordinate assembly (`coo`),
//! on 1 and 2 ranks, in a dam break (the pattern changes in most steps and repeats in some, so both
//! the rebuild and the refill are exercised).
//!
//! Why exact equality: all three store the same entries in the same order (sorted columns, the
//! diagonal block and the off-diagonal block in PETSc's layout), so MatMult, the Jacobi diagonal and
//! hence every iterate of CG are the same floating-point operations. Any difference in a stored value,
//! its position, or a stale value left from the previous step changes the series in the last digits.
//!
//! The upper-triangle form (`upper`, SBAIJ, Jacobi's default, refilled in place) multiplies in another
//! order, so its run
//! matches the split one to round-off instead: 1e-10 of each column's scale, where the two differ by
//! 1e-14 at most over these 80 steps and one stale or misplaced value moves a pressure, and with it
//! the series, by far more.
mod common;

/// Non-timing columns of series.csv, row by row, as written.
fn series(dir: &std::path::Path) -> Vec<Vec<(String, String)>> {
    let text = std::fs::read_to_string(dir.join("series.csv")).expect("series.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    lines
        .map(|l| {
            header
                .iter()
                .zip(l.split(','))
                .filter(|(h, _)| **h != "wall_time" && !h.starts_with("t_"))
                .map(|(h, v)| (h.to_string(), v.to_string()))
                .collect()
        })
        .collect()
}

/// Runs the dam break; returns the series and the share of steps that refilled the matrix, %.
fn run(np: usize, method: &str) -> (Vec<Vec<(String, String)>>, f64) {
    let dir = common::scratch(&format!("ppe_assembly_{np}_{method}"));
    let out = common::run(
        np,
        &[
            "run",
            "cases/dam_break_2d.toml",
            "--max-steps",
            "80",
            "-q",
            "--out",
            dir.to_str().unwrap(),
            "-mps_ppe_assembly",
            method,
        ],
        300,
    );
    let text = common::text(&out);
    assert!(
        out.status.success(),
        "{method} on {np} ranks failed:\n{text}"
    );
    let reused = text
        .split("matrix pattern reused in ")
        .nth(1)
        .and_then(|s| s.split('%').next())
        .and_then(|s| s.trim().parse::<f64>().ok())
        .unwrap_or_else(|| panic!("no reuse share in:\n{text}"));
    (series(&dir), reused)
}

#[test]
fn kept_matrix_gives_the_same_run_as_a_new_one_each_step() {
    for np in [0, 2] {
        let (inserted, none) = run(np, "insert");
        assert_eq!(none, 0.0, "insertion never reuses a matrix");
        for method in ["split", "coo"] {
            let (kept, reused) = run(np, method);
            println!("np={np} {method}: pattern reused in {reused}% of steps");
            assert!(
                reused > 0.0 && reused < 100.0,
                "{method} on {np} ranks: {reused}% reused, so refill and rebuild are not both tested"
            );
            assert_eq!(kept.len(), inserted.len(), "{method} on {np} ranks: rows");
            for (k, (a, b)) in kept.iter().zip(&inserted).enumerate() {
                assert_eq!(
                    a, b,
                    "{method} on {np} ranks differs from insert at row {k}"
                );
            }
        }
    }
}

/// Largest |a - b| / max |a| over the numeric columns, and whether the integer columns agree.
fn largest_difference(a: &[Vec<(String, String)>], b: &[Vec<(String, String)>]) -> (f64, String) {
    let mut worst = (0.0, String::new());
    let n = a[0].len();
    for c in 0..n {
        let col = |s: &[Vec<(String, String)>]| -> Vec<f64> {
            s.iter()
                .map(|r| r[c].1.parse::<f64>().unwrap_or(0.0))
                .collect()
        };
        let (x, y) = (col(a), col(b));
        let scale = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if scale == 0.0 {
            continue;
        }
        let d = x
            .iter()
            .zip(&y)
            .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()))
            / scale;
        if d > worst.0 {
            worst = (d, a[0][c].0.clone());
        }
    }
    worst
}

#[test]
fn upper_triangle_matrix_gives_the_split_run_to_round_off() {
    for np in [0, 2] {
        let (split, _) = run(np, "split");
        let (upper, reused) = run(np, "upper");
        assert!(
            reused > 0.0 && reused < 100.0,
            "upper on {np} ranks: {reused}% reused, so refill and rebuild are not both tested"
        );
        assert_eq!(upper.len(), split.len(), "upper on {np} ranks: rows");
        let (d, column) = largest_difference(&split, &upper);
        assert!(
            d < 1e-10,
            "upper on {np} ranks: {column} differs from split by {d:e} of its scale"
        );
    }
}
