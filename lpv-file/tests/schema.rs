//! The controller-file contract: the shipped and the reference controllers load through it, a
//! broken file's error names the JSON path and the value, the interpolation rule against
//! independent truth, and the eigenvalues against matrices with known spectra.

use lpv_file::{Error, GriddedController, GriddedLpv, PlanarLpv, eigenvalues, spectral_radius};
use nalgebra::DMatrix;
use serde_json::{Value, json};

fn repo_file(rel: &str) -> String {
    let path = format!("{}/../{rel}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// Every matrix entry of every point equals the raw JSON number (read without the schema).
fn assert_matches_raw(c: &GriddedLpv, raw: &Value) {
    assert_eq!(c.points.len(), raw["points"].as_array().unwrap().len());
    for (k, pt) in c.points.iter().enumerate() {
        for (key, m) in [("A", &pt.a), ("B", &pt.b), ("C", &pt.c), ("D", &pt.d)] {
            for i in 0..m.nrows() {
                for j in 0..m.ncols() {
                    let want = raw["points"][k][key][i][j].as_f64().unwrap();
                    assert_eq!(
                        m[(i, j)].to_bits(),
                        want.to_bits(),
                        "points[{k}].{key}[{i}][{j}]"
                    );
                }
            }
        }
    }
}

#[test]
fn reference_controllers_load() {
    let text = repo_file("controllers/reference/hippocampus-lpvtools-controllers.json");
    let raw: Value = serde_json::from_str(&text).unwrap();
    for (key, dims, inputs) in [("inner", 4, 3), ("outer", 5, 3)] {
        let c = GriddedLpv::from_json_str(&text, Some(key)).unwrap();
        assert_eq!(c.grid.dims(), dims, "{key}");
        assert_eq!((c.m, c.p), (inputs, 3), "{key}");
        assert!(c.n > 0, "{key}");
        assert_eq!(c.grid.len(), c.points.len());
        assert_matches_raw(&c, &raw[key]);
    }
    let planar = PlanarLpv::from_json_str(&text, "planar_unicycle").unwrap();
    assert!(planar.ts > 0.0 && planar.n > 0);
    assert_eq!(
        planar.k1[0][(0, 0)],
        raw["planar_unicycle"]["Ak1"][0][0].as_f64().unwrap()
    );
}

#[test]
fn shoal_controllers_load_and_round_trip() {
    for name in ["inner", "outer"] {
        let text = repo_file(&format!("controllers/{name}.json"));
        let raw: Value = serde_json::from_str(&text).unwrap();
        let c = GriddedLpv::from_json_str(&text, None).unwrap();
        assert_matches_raw(&c, &raw);
        // The file type writes back what it read, field for field.
        let file: GriddedController = serde_json::from_value(raw.clone()).unwrap();
        assert_eq!(serde_json::to_value(&file).unwrap(), raw, "{name}");
    }
    let outer: GriddedController =
        serde_json::from_str(&repo_file("controllers/outer.json")).unwrap();
    assert_eq!(outer.frame.as_deref(), Some("body"));
    assert!(outer.handle.unwrap() > 0.0);
    let raw: Value = serde_json::from_str(&repo_file("controllers/planar.json")).unwrap();
    let p = PlanarLpv::from_json("planar", &raw).unwrap();
    assert_eq!(p.k0[3].shape(), (2, 2));
    let file: lpv_file::PlanarController = serde_json::from_value(raw.clone()).unwrap();
    assert_eq!(serde_json::to_value(&file).unwrap(), raw);
}

/// A 3 x 2 grid of 1-state, 1-input, 1-output systems.
fn small() -> Value {
    let points: Vec<Value> = (0..6)
        .map(|k| {
            json!({"index": [k / 2, k % 2], "A": [[-1.0 - k as f64]], "B": [[1.0]],
                   "C": [[1.0]], "D": [[k as f64]]})
        })
        .collect();
    json!({"scheduling": ["x", "y"], "grid": [[0.0, 1.0, 3.0], [-1.0, 1.0]],
           "inputs": ["e"], "outputs": ["u"], "points": points})
}

fn err(v: &Value) -> String {
    let e = GriddedLpv::from_json("inner", v).unwrap_err();
    assert!(matches!(e, Error::Field { .. }), "{e:?}");
    e.to_string()
}

#[test]
fn broken_files_are_refused_naming_path_and_value() {
    // Wrong type deep inside a matrix: path and value.
    let mut v = small();
    v["points"][3]["A"] = json!([[1.0], ["NaN"]]);
    let msg = err(&v);
    assert!(msg.starts_with("inner.points[3].A[1][0]: "), "{msg}");
    assert!(msg.contains("\"NaN\""), "{msg}");
    v["points"][3]["A"] = json!([[null]]);
    let msg = err(&v);
    assert!(
        msg.starts_with("inner.points[3].A[0][0]: ") && msg.contains("null"),
        "{msg}"
    );
    // A row of the wrong length: the row, its length and the expected size.
    let mut v = small();
    v["points"][4]["B"] = json!([[1.0, 2.0]]);
    let msg = err(&v);
    assert!(
        msg.starts_with("inner.points[4].B[0]: has 2 entries, expected 1 (1x1)"),
        "{msg}"
    );
    assert!(msg.contains("#4 [2, 0] (x=3, y=-1)"), "{msg}");
    // A state dimension that changes between points.
    let mut v = small();
    v["points"][5]["A"] = json!([[1.0, 0.0], [0.0, 1.0]]);
    assert!(err(&v).starts_with("inner.points[5].A: has 2 rows, expected 1x1"));
    // A missing matrix, a missing point, indices out of order, a decreasing axis.
    let mut v = small();
    v["points"][2].as_object_mut().unwrap().remove("D");
    let msg = err(&v);
    assert!(
        msg.starts_with("inner.points[2]: missing field `D`"),
        "{msg}"
    );
    let mut v = small();
    v["points"].as_array_mut().unwrap().pop();
    assert!(err(&v).contains("inner.points: has 5 points but the axes span 6 (= [3, 2])"));
    let mut v = small();
    v["points"][1]["index"] = json!([1, 0]);
    let msg = err(&v);
    assert!(
        msg.starts_with("inner.points[1].index: = [1, 0], but row-major"),
        "{msg}"
    );
    let mut v = small();
    v["grid"][0] = json!([0.0, 3.0, 1.0]);
    let msg = err(&v);
    assert!(
        msg.starts_with("inner.grid[0]: ") && msg.contains("[0.0, 3.0, 1.0]"),
        "{msg}"
    );
    let mut v = small();
    v["time"] = json!("discrete");
    assert!(err(&v).starts_with("inner.time: = \"discrete\""));
    // A planar controller with a non-positive period.
    let mut p: Value = serde_json::from_str(&repo_file("controllers/planar.json")).unwrap();
    p["Ts"] = json!(-0.01);
    let e = PlanarLpv::from_json("planar_unicycle", &p)
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("planar_unicycle.Ts: = -0.01"), "{e}");
    p["Ts"] = json!("fast");
    let e = PlanarLpv::from_json("planar_unicycle", &p)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("planar_unicycle.Ts: ") && e.contains("\"fast\""),
        "{e}"
    );
}

/// A gridded 0-state gain controller on `axes` whose D at each grid point is `f(point)`.
fn gain_table(axes: &[Vec<f64>], f: &dyn Fn(&[f64]) -> f64) -> GriddedLpv {
    let grid = lpv_file::Grid::new(axes.to_vec()).unwrap();
    let systems: Vec<_> = (0..grid.len())
        .map(|k| lpv_file::StateSpace::gain(DMatrix::from_element(1, 1, f(&grid.coordinates(k)))))
        .collect();
    let names = (0..axes.len()).map(|k| format!("x{k}")).collect();
    GriddedController::from_systems(names, &grid, vec!["e".into()], vec!["u".into()], &systems)
        .validate("gain")
        .unwrap()
}

#[test]
fn interpolation_reproduces_multilinear_functions_and_clamps() {
    // Any function that is affine in each variable separately is reproduced exactly inside the
    // box by multilinear interpolation, whatever the (non-uniform) grid: independent truth.
    let f = |x: &[f64]| 0.3 - 1.2 * x[0] + 2.0 * x[1] * x[2] + 0.7 * x[0] * x[1] * x[2] - x[2];
    let axes = vec![
        vec![-2.0, -0.5, 0.1, 2.0],
        vec![0.0, 1.0],
        vec![-1.0, 0.3, 0.4, 5.0],
    ];
    let c = gain_table(&axes, &f);
    let mut s = 12345u64;
    let mut unit = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..500 {
        let rho: Vec<f64> = axes
            .iter()
            .map(|a| a[0] + unit() * (a[a.len() - 1] - a[0]))
            .collect();
        let got = c.interpolate(&rho).unwrap().d[(0, 0)];
        assert!(
            (got - f(&rho)).abs() < 1e-12,
            "{rho:?}: {got} vs {}",
            f(&rho)
        );
        // Outside the box: the value at the clamped point.
        let out: Vec<f64> = rho
            .iter()
            .zip(&axes)
            .map(|(r, a)| r + 2.0 * (a[a.len() - 1] - a[0]))
            .collect();
        let edge: Vec<f64> = axes.iter().map(|a| a[a.len() - 1]).collect();
        assert!((c.interpolate(&out).unwrap().d[(0, 0)] - f(&edge)).abs() < 1e-12);
    }
    // At grid points the value is the point's own, to the bit.
    for k in 0..c.grid.len() {
        let p = c.grid.coordinates(k);
        assert_eq!(
            c.interpolate(&p).unwrap().d[(0, 0)].to_bits(),
            f(&p).to_bits()
        );
    }
    // Not multilinear: x^2 on one axis is the chord between nodes (the hat-function formula).
    let c = gain_table(&[vec![0.0, 1.0, 3.0]], &|x| x[0] * x[0]);
    for (x, want) in [(0.5, 0.5), (2.0, 5.0), (2.5, 7.0), (-1.0, 0.0), (4.0, 9.0)] {
        assert!(
            (c.interpolate(&[x]).unwrap().d[(0, 0)] - want).abs() < 1e-15,
            "{x}"
        );
    }
    assert!(matches!(
        c.interpolate(&[0.0, 1.0]),
        Err(Error::Dimension(_))
    ));
}

#[test]
fn eigenvalues_of_matrices_with_known_spectra() {
    // Companion matrix of (s + 1)(s + 2)((s + 3)^2 + 16)(s + 1e5): a stiff spectrum with a pair.
    let roots = [
        (-1.0, 0.0),
        (-2.0, 0.0),
        (-3.0, 4.0),
        (-3.0, -4.0),
        (-1e5, 0.0),
    ];
    // Polynomial coefficients by multiplying out (complex arithmetic, real result).
    let mut poly = vec![nalgebra::Complex::new(1.0, 0.0)];
    for &(re, im) in &roots {
        let r = nalgebra::Complex::new(re, im);
        let mut next = vec![nalgebra::Complex::new(0.0, 0.0); poly.len() + 1];
        for (k, c) in poly.iter().enumerate() {
            next[k] += c;
            next[k + 1] -= c * r;
        }
        poly = next;
    }
    let n = roots.len();
    let comp = DMatrix::from_fn(n, n, |i, j| {
        if i == 0 {
            -poly[j + 1].re
        } else if j + 1 == i {
            1.0
        } else {
            0.0
        }
    });
    let mut ev = eigenvalues(&comp).unwrap();
    ev.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    let mut want: Vec<_> = roots
        .iter()
        .map(|&(re, im)| nalgebra::Complex::new(re, im))
        .collect();
    want.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    for (g, w) in ev.iter().zip(&want) {
        assert!((g - w).norm() <= 1e-8 * w.norm().max(1.0), "{g} vs {w}");
    }
    // A rotation-scaling block inside a similarity transform: modulus 2 exactly.
    let r = DMatrix::from_row_slice(3, 3, &[1.2, -1.6, 0.0, 1.6, 1.2, 0.0, 0.0, 0.0, 0.5]);
    let t = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 0.0, 0.0, 1.0, 3.0, 1.0, 0.0, 1.0]);
    let m = &t * r * t.clone().try_inverse().unwrap();
    assert!(
        (spectral_radius(&m) - 2.0).abs() < 1e-12,
        "{}",
        spectral_radius(&m)
    );
    assert_eq!(spectral_radius(&DMatrix::zeros(0, 0)), 0.0);
}
