//! PNG plots of a run, after the paper's figures: trajectories with the communication links at
//! the end (Fig. 7 in 3D, Fig. 9 in the plane over the field), lambda2(t) (Fig. 8), the
//! distance to the source over time, and for the helix the reference against the vehicle and
//! the tracking error (Figs. 5, 6).

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::digest::Digest;
use crate::scenario::Loaded;
use crate::swarm_geometry::dist;

type PlotResult<T> = Result<T, Box<dyn std::error::Error>>;

const SIZE: (u32, u32) = (1000, 800);

pub(crate) fn palette(i: usize) -> RGBColor {
    let c = Palette99::pick(i).to_rgba();
    RGBColor(c.0, c.1, c.2)
}

/// The communication links at the end: grey, under the paths.
const LINK: RGBColor = RGBColor(110, 110, 110);

/// A vehicle's colour for its path: the palette's, darkened so that its light entries (pink,
/// pale cyan) still show as a line on white and on the field's shading.
fn path_colour(i: usize) -> RGBColor {
    let RGBColor(r, g, b) = palette(i);
    let dark = |x: u8| (f64::from(x) * 0.75) as u8;
    RGBColor(dark(r), dark(g), dark(b))
}

fn raw_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    lo.is_finite().then_some((lo, hi))
}

/// The data's range with 5 % margins (1 unit around a constant).
pub(crate) fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    match raw_range(values) {
        None => (0.0, 1.0),
        Some((lo, hi)) if hi - lo < 1e-12 => (lo - 0.5, hi + 0.5),
        Some((lo, hi)) => {
            let pad = (hi - lo) * 0.05;
            (lo - pad, hi + pad)
        }
    }
}

fn link_range(loaded: &Loaded) -> f64 {
    loaded.flock_range()
}

/// The plotted rows (the digest's history): times, positions, and the series by name.
struct Rows {
    times: Vec<f64>,
    pos: Vec<Vec<[f64; 3]>>,
    lambda2: Option<Vec<f64>>,
    track_error: Option<Vec<f64>>,
}

impl Rows {
    fn of(d: &Digest) -> Self {
        let s = || d.history.samples();
        Rows {
            times: s().map(|s| s.t).collect(),
            pos: s().map(|s| s.positions.clone()).collect(),
            lambda2: d.has_lambda2().then(|| s().map(|s| s.lambda2).collect()),
            track_error: d
                .has_track_error()
                .then(|| s().map(|s| s.track_error).collect()),
        }
    }
}

/// Writes every plot that applies to the scenario; returns the files.
pub fn write_all(dir: &Path, loaded: &Loaded, digest: &Digest) -> PlotResult<Vec<PathBuf>> {
    let mut out = Vec::new();
    let rows = Rows::of(digest);
    let pos = &rows.pos;
    let t_end = rows.times.last().copied().unwrap_or(0.0);
    if loaded.scenario.helix.is_some() {
        out.push(helix(dir, loaded, &rows.times, pos)?);
        if let Some(p) = tracking_error(dir, &rows)? {
            out.push(p);
        }
        return Ok(out);
    }
    if loaded.scenario.dim == 3 {
        out.push(trajectories_3d(dir, loaded, pos, t_end)?);
    } else {
        out.push(trajectories_planar(dir, loaded, pos, t_end)?);
    }
    if let Some(l) = &rows.lambda2 {
        out.push(series_plot(
            &dir.join("lambda2.png"),
            "Algebraic connectivity lambda2 of the proximity graph",
            "lambda2",
            &rows.times,
            &[("lambda2".into(), l.clone())],
        )?);
    }
    out.push(distance_plot(dir, loaded, &rows.times, pos)?);
    Ok(out)
}

fn links(last: &[[f64; 3]], r: f64, dim: usize) -> Vec<(usize, usize)> {
    let mut l = Vec::new();
    for i in 0..last.len() {
        for j in i + 1..last.len() {
            if dist(&last[i], &last[j], dim) < r {
                l.push((i, j));
            }
        }
    }
    l
}

/// A drifting source: where it was at the start, and at the end.
type Drift = ([f64; 3], [f64; 3]);

/// The source positions to mark (at the start, and at the end where they drifted) and the
/// drifting ones as (start, end) pairs.
fn source_marks(loaded: &Loaded, t_end: f64) -> (Vec<[f64; 3]>, Vec<Drift>) {
    let mut sources = loaded.sources_at(0.0);
    let moved: Vec<Drift> = sources
        .iter()
        .copied()
        .zip(loaded.sources_at(t_end))
        .filter(|(a, b)| a != b)
        .collect();
    sources.extend(moved.iter().map(|m| m.1));
    (sources, moved)
}

fn trajectories_3d(
    dir: &Path,
    loaded: &Loaded,
    pos: &[Vec<[f64; 3]>],
    t_end: f64,
) -> PlotResult<PathBuf> {
    let path = dir.join("trajectories.png");
    let root = BitMapBackend::new(&path, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let all = || pos.iter().flatten();
    let (sources, moved) = source_marks(loaded, t_end);
    let xr = range(all().map(|p| p[0]).chain(sources.iter().map(|s| s[0])));
    let yr = range(all().map(|p| p[1]).chain(sources.iter().map(|s| s[1])));
    let zr = range(all().map(|p| p[2]).chain(sources.iter().map(|s| s[2])));
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{}: {} agents, trajectories and links at the end",
                loaded.scenario.name, loaded.scenario.agents
            ),
            ("sans-serif", 24),
        )
        .margin(20)
        .build_cartesian_3d(xr.0..xr.1, zr.0..zr.1, yr.0..yr.1)?;
    chart.with_projection(|mut p| {
        p.yaw = 0.6;
        p.pitch = 0.35;
        p.scale = 0.85;
        p.into_matrix()
    });
    chart
        .configure_axes()
        .x_labels(6)
        .y_labels(6)
        .z_labels(6)
        .draw()?;
    // Paper Fig. 7: the lattice at the end under each vehicle's path, drawn as one solid line
    // from its start (a square) to its place in the lattice (a ringed dot), so a reader can
    // follow every vehicle; thin grey links, so the paths stay visible through the lattice.
    if let Some(last) = pos.last() {
        for (i, j) in links(last, link_range(loaded), 3) {
            let (a, b) = (last[i], last[j]);
            chart.draw_series(LineSeries::new(
                [(a[0], a[2], a[1]), (b[0], b[2], b[1])],
                LINK.stroke_width(1),
            ))?;
        }
    }
    let n = pos.first().map_or(0, Vec::len);
    for i in 0..n {
        let c = path_colour(i);
        let pts: Vec<(f64, f64, f64)> = pos.iter().map(|p| (p[i][0], p[i][2], p[i][1])).collect();
        chart.draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))?;
        if let (Some(&first), Some(&last)) = (pts.first(), pts.last()) {
            chart.draw_series(std::iter::once(
                EmptyElement::at(first) + Rectangle::new([(-4, -4), (4, 4)], c.filled()),
            ))?;
            chart.draw_series(std::iter::once(
                EmptyElement::at(last)
                    + Circle::new((0, 0), 6, c.filled())
                    + Circle::new((0, 0), 6, BLACK.stroke_width(2)),
            ))?;
        }
    }
    for (a, b) in &moved {
        chart.draw_series(LineSeries::new(
            [(a[0], a[2], a[1]), (b[0], b[2], b[1])],
            RED.stroke_width(2),
        ))?;
    }
    chart.draw_series(
        sources
            .iter()
            .map(|s| Cross::new((s[0], s[2], s[1]), 10, RED.stroke_width(3))),
    )?;
    root.draw(&Text::new(
        "axes: x (N), z (D, depth), y (E); square: start, ringed dot: end; x: source (start, end)",
        (20, 50),
        ("sans-serif", 16),
    ))?;
    root.present()?;
    Ok(path.clone())
}

fn trajectories_planar(
    dir: &Path,
    loaded: &Loaded,
    pos: &[Vec<[f64; 3]>],
    t_end: f64,
) -> PlotResult<PathBuf> {
    let path = dir.join("trajectories.png");
    let root = BitMapBackend::new(&path, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let all = || pos.iter().flatten();
    let (sources, moved) = source_marks(loaded, t_end);
    let xr = range(all().map(|p| p[0]).chain(sources.iter().map(|s| s[0])));
    let yr = range(all().map(|p| p[1]).chain(sources.iter().map(|s| s[1])));
    let z = loaded.scenario.initial.plane_z;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{}: {} agents over the field F, trajectories, links at the end",
                loaded.scenario.name, loaded.scenario.agents
            ),
            ("sans-serif", 22),
        )
        .margin(20)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
    chart
        .configure_mesh()
        .x_desc("x (N) [m]")
        .y_desc("y (E) [m]")
        .draw()?;
    // The field as shaded bands of F (darker = more concentrated), with band edges: contours.
    let (nx, ny) = (200usize, 160usize);
    let (dx, dy) = ((xr.1 - xr.0) / nx as f64, (yr.1 - yr.0) / ny as f64);
    // F at t = 0 as field.fmu computes it: fmu-field's own formulas and defaults.
    let field = loaded.field();
    let mut vals = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            let x = [
                xr.0 + (i as f64 + 0.5) * dx,
                yr.0 + (j as f64 + 0.5) * dy,
                z,
            ];
            vals.push(field.as_ref().map_or(0.0, |f| f.eval(x, 0.0).f));
        }
    }
    let (lo, hi) = range(vals.iter().copied());
    let bands = 12.0;
    chart.draw_series(
        (0..ny)
            .flat_map(|j| (0..nx).map(move |i| (i, j)))
            .map(|(i, j)| {
                let v = vals[j * nx + i];
                let level = ((hi - v) / (hi - lo) * bands).floor() / bands;
                let shade = (255.0 - 120.0 * level) as u8;
                let x0 = xr.0 + i as f64 * dx;
                let y0 = yr.0 + j as f64 * dy;
                Rectangle::new(
                    [(x0, y0), (x0 + dx, y0 + dy)],
                    RGBColor(shade, shade, 255).filled(),
                )
            }),
    )?;
    // As in 3D (paper Fig. 9): the links at the end, then each path solid from its square to
    // its ringed dot.
    if let Some(last) = pos.last() {
        for (i, j) in links(last, link_range(loaded), 2) {
            chart.draw_series(LineSeries::new(
                [(last[i][0], last[i][1]), (last[j][0], last[j][1])],
                LINK.stroke_width(1),
            ))?;
        }
    }
    let n = pos.first().map_or(0, Vec::len);
    for i in 0..n {
        let c = path_colour(i);
        let pts: Vec<(f64, f64)> = pos.iter().map(|p| (p[i][0], p[i][1])).collect();
        chart.draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))?;
        if let (Some(&first), Some(&last)) = (pts.first(), pts.last()) {
            chart.draw_series(std::iter::once(
                EmptyElement::at(first) + Rectangle::new([(-4, -4), (4, 4)], c.filled()),
            ))?;
            chart.draw_series(std::iter::once(
                EmptyElement::at(last)
                    + Circle::new((0, 0), 6, c.filled())
                    + Circle::new((0, 0), 6, BLACK.stroke_width(2)),
            ))?;
        }
    }
    for (a, b) in &moved {
        chart.draw_series(LineSeries::new(
            [(a[0], a[1]), (b[0], b[1])],
            RED.stroke_width(2),
        ))?;
    }
    chart.draw_series(
        sources
            .iter()
            .map(|s| Cross::new((s[0], s[1]), 10, RED.stroke_width(3))),
    )?;
    root.present()?;
    Ok(path.clone())
}

fn series_plot(
    path: &Path,
    title: &str,
    y_desc: &str,
    t: &[f64],
    series: &[(String, Vec<f64>)],
) -> PlotResult<PathBuf> {
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let (t0, t1) = (
        t.first().copied().unwrap_or(0.0),
        t.last().copied().unwrap_or(1.0),
    );
    let (lo, hi) = range(series.iter().flat_map(|s| s.1.iter().copied()));
    // Non-negative quantities (distances, lambda2, errors) are drawn from 0.
    let nonneg =
        raw_range(series.iter().flat_map(|s| s.1.iter().copied())).is_some_and(|(l, _)| l >= 0.0);
    let lo = if nonneg { 0.0 } else { lo };
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(20)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(t0..t1.max(t0 + 1e-9), lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(y_desc)
        .draw()?;
    for (i, (name, v)) in series.iter().enumerate() {
        let c = if series.len() == 1 { BLUE } else { palette(i) };
        let width = if name.starts_with("centroid") { 3 } else { 1 };
        chart
            .draw_series(LineSeries::new(
                t.iter().copied().zip(v.iter().copied()),
                c.stroke_width(width),
            ))?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    if series.len() <= 6 {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    Ok(path.to_owned())
}

fn distance_plot(
    dir: &Path,
    loaded: &Loaded,
    times: &[f64],
    pos: &[Vec<[f64; 3]>],
) -> PlotResult<PathBuf> {
    let dim = loaded.scenario.dim;
    let n_src = loaded.sources_at(0.0).len();
    // Per source: the centroid distance of the agents nearest to that source at each time.
    let mut series: Vec<(String, Vec<f64>)> = (0..n_src)
        .map(|j| {
            (
                format!("centroid of group {} to source {}", j + 1, j + 1),
                Vec::new(),
            )
        })
        .collect();
    let mut nearest = vec![Vec::new(); pos.first().map_or(0, Vec::len)];
    for (t, p) in times.iter().zip(pos) {
        let src = loaded.sources_at(*t);
        let (_, centroid, near) = crate::swarm_geometry::groups(p, &src, dim);
        for (j, c) in centroid.into_iter().enumerate() {
            series[j].1.push(c);
        }
        for (i, d) in near.into_iter().enumerate() {
            nearest[i].push(d);
        }
    }
    series.extend(
        nearest
            .into_iter()
            .enumerate()
            .map(|(i, d)| (format!("agent {}", i + 1), d)),
    );
    series_plot(
        &dir.join("distance_to_source.png"),
        "Distance to the nearest source: agents (thin), group centroids (thick)",
        "distance [m]",
        times,
        &series,
    )
}

fn helix(dir: &Path, loaded: &Loaded, times: &[f64], pos: &[Vec<[f64; 3]>]) -> PlotResult<PathBuf> {
    let path = dir.join("helix.png");
    let Some(h) = &loaded.scenario.helix else {
        return Err("not a helix scenario".into());
    };
    let reference: Vec<[f64; 3]> = times.iter().map(|&t| Loaded::helix_at(h, t).0).collect();
    let root = BitMapBackend::new(&path, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let all = || pos.iter().flatten().chain(reference.iter());
    let xr = range(all().map(|p| p[0]));
    let yr = range(all().map(|p| p[1]));
    let zr = range(all().map(|p| p[2]));
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Helix tracking: reference (red) and vehicle (blue)",
            ("sans-serif", 24),
        )
        .margin(20)
        .build_cartesian_3d(xr.0..xr.1, zr.0..zr.1, yr.0..yr.1)?;
    chart.with_projection(|mut p| {
        p.yaw = 0.6;
        p.pitch = 0.3;
        p.scale = 0.85;
        p.into_matrix()
    });
    chart.configure_axes().draw()?;
    chart.draw_series(LineSeries::new(
        reference.iter().map(|p| (p[0], p[2], p[1])),
        RED.stroke_width(2),
    ))?;
    chart.draw_series(LineSeries::new(
        pos.iter().map(|p| (p[0][0], p[0][2], p[0][1])),
        BLUE.stroke_width(2),
    ))?;
    root.present()?;
    Ok(path.clone())
}

fn tracking_error(dir: &Path, rows: &Rows) -> PlotResult<Option<PathBuf>> {
    let Some(e) = &rows.track_error else {
        return Ok(None);
    };
    series_plot(
        &dir.join("tracking_error.png"),
        "Tracking error ||q_ref - x||",
        "error [m]",
        &rows.times,
        &[("track_error".into(), e.clone())],
    )
    .map(Some)
}
