//! flock.gif (`shoal simulate --animate`): the run as an animation of [`FRAMES`] frames at
//! [`FPS`], whatever its length. Each frame shows the agents (in the colours of
//! trajectories.png) with a short trail, their links (pairs closer than the flock's range r, as
//! flock.fmu counts them), the sources (moving where they drift), the simulated time, and for
//! planar runs the field F as the plots shade it, with its contours. 3D runs are drawn in two
//! panels at one scale: the top view (x, y) and the side view (x, z with depth downwards).
//!
//! Fast because little is drawn twice: the titles, axes and a steady field are drawn once into a
//! background that every frame copies, and the GIF stores of each frame only the rectangle that
//! changed, with the unchanged pixels in it transparent.

use std::borrow::Cow;
use std::collections::HashMap;
use std::io::Write as _;
use std::ops::Range;
use std::path::{Path, PathBuf};

use fmu_flock::neighbors::CellGrid;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::digest::{Digest, Sample};
use crate::plots::{palette, range};
use crate::scenario::Loaded;

type AnimResult<T> = Result<T, AnimError>;

/// Why flock.gif could not be made: nothing to draw, a Ctrl-C, or the drawing, encoding or file
/// system's error.
#[derive(Debug, thiserror::Error)]
pub enum AnimError {
    /// The run recorded no rows.
    #[error("no rows recorded")]
    NoRows,
    /// A Ctrl-C before a frame.
    #[error("interrupted (Ctrl-C)")]
    Interrupted,
    /// plotters could not draw a frame.
    #[error("{0}")]
    Draw(#[from] DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>),
    /// The GIF encoder's error.
    #[error("{0}")]
    Gif(#[from] gif::EncodingError),
    /// The temporary file or the rename.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// Any of them, with the file.
    #[error("{}: {source}", path.display())]
    File {
        /// flock.gif.
        path: PathBuf,
        /// Why.
        source: Box<AnimError>,
    },
}

/// Frames per second: 10, a delay of exactly 10 hundredths of a second (GIF's unit).
pub const FPS: u32 = 10;
/// Seconds of animation, whatever the run's length.
pub const SECONDS: u32 = 15;
pub const FRAMES: usize = (FPS * SECONDS) as usize;
/// Frame size of 3D runs (two panels side by side) and of planar runs, in pixels.
pub const SIZE_3D: (u32, u32) = (1160, 600);
pub const SIZE_PLANAR: (u32, u32) = (900, 680);
/// Height of the title lines above the panels (px).
const HEADER: u32 = 56;
/// Frames of trail behind each agent (1 s of animation).
const TRAIL: usize = 10;
/// The field's shading, as in trajectories.png: this many bands from white to the darkest blue.
const BANDS: f64 = 12.0;
const CONTOUR: RGBColor = RGBColor(90, 90, 200);

/// What one panel shows: x (N) across, and y (E) up or z (D) down.
#[derive(Debug, Clone, Copy)]
struct View {
    title: &'static str,
    /// 1: y upwards; 2: z (depth) downwards, plotted as -z.
    vertical: usize,
    desc: &'static str,
}

const TOP: View = View {
    title: "top view",
    vertical: 1,
    desc: "y (E) [m]",
};
/// Planar runs: the plane over the field.
const PLANE: View = View {
    title: "field F (darker: more concentrated; lines: its contours)",
    vertical: 1,
    desc: "y (E) [m]",
};
const SIDE: View = View {
    title: "side view (depth down)",
    vertical: 2,
    desc: "z (D, depth) [m]",
};

impl View {
    /// A position in the panel's coordinates.
    fn at(&self, p: &[f64; 3]) -> (f64, f64) {
        if self.vertical == 2 {
            (p[0], -p[2])
        } else {
            (p[0], p[1])
        }
    }
}

/// A panel as drawn in the background: where its data land in the frame.
struct Panel {
    view: View,
    spec: Cartesian2d<RangedCoordf64, RangedCoordf64>,
    pixels: (Range<i32>, Range<i32>),
    x: (f64, f64),
    y: (f64, f64),
}

/// The recorded rows, and positions at any time between them.
struct Rows<'a>(Vec<&'a Sample>);

impl Rows<'_> {
    /// Positions at `t`, linear between the rows around it (so that a run shorter than the
    /// animation still moves smoothly), the first or last row outside them.
    fn at(&self, t: f64) -> Vec<[f64; 3]> {
        let r = &self.0;
        let i = r.partition_point(|s| s.t <= t);
        if i == 0 {
            return r[0].positions.clone();
        }
        if i == r.len() {
            return r[i - 1].positions.clone();
        }
        let (a, b) = (r[i - 1], r[i]);
        let w = (t - a.t) / (b.t - a.t);
        a.positions
            .iter()
            .zip(&b.positions)
            .map(|(p, q)| std::array::from_fn(|k| p[k] + w * (q[k] - p[k])))
            .collect()
    }
}

/// The frames' simulated times: [`FRAMES`] evenly spaced from `t0` to `t1` (s).
pub fn frame_times(t0: f64, t1: f64) -> Vec<f64> {
    (0..FRAMES)
        .map(|k| t0 + (t1 - t0) * k as f64 / (FRAMES - 1) as f64)
        .collect()
}

/// Axis labels without float noise, and without "-0" (the side view plots -z).
fn label(v: f64) -> String {
    format!("{}", (v * 1000.0).round() / 1000.0 + 0.0)
}

/// The field and how it is shaded: the scenario's field as fmu-field evaluates it, at the
/// plane's depth, in bands over its range at the first frame.
struct Shading {
    field: fmu_field::Field,
    z: f64,
    lo: f64,
    hi: f64,
    /// Whether the field changes with time (then every frame shades it anew).
    moving: bool,
}

impl Shading {
    fn new(loaded: &Loaded, panel: &Panel, t0: f64) -> Option<Self> {
        let field = loaded.field()?;
        let moving = field.kind == fmu_field::FieldKind::TimeVarying
            && field
                .sources
                .iter()
                .any(|s| s.velocity != [0.0; 3] || s.amplitude_rate != 0.0);
        let mut s = Shading {
            field,
            z: loaded.scenario.initial.plane_z,
            lo: 0.0,
            hi: 1.0,
            moving,
        };
        (s.lo, s.hi) = range(s.values(panel, t0).into_iter());
        Some(s)
    }

    /// F at the centre of every pixel of the panel's plotting area, row by row.
    fn values(&self, p: &Panel, t: f64) -> Vec<f64> {
        let (px, py) = &p.pixels;
        let (w, h) = ((px.end - px.start) as f64, (py.end - py.start) as f64);
        let mut v = Vec::with_capacity(px.len() * py.len());
        for j in py.clone() {
            let y = p.y.1 - (f64::from(j - py.start) + 0.5) / h * (p.y.1 - p.y.0);
            for i in px.clone() {
                let x = p.x.0 + (f64::from(i - px.start) + 0.5) / w * (p.x.1 - p.x.0);
                v.push(self.field.eval([x, y, self.z], t).f);
            }
        }
        v
    }

    /// Shades the panel's plotting area of the RGB frame `buf` (`width` px wide) with the field
    /// at `t`: darker = more concentrated (as trajectories.png), band edges drawn as contours.
    fn paint(&self, buf: &mut [u8], width: u32, p: &Panel, t: f64) {
        let (px, py) = &p.pixels;
        let w = px.len();
        let band: Vec<u8> = self
            .values(p, t)
            .into_iter()
            .map(|v| ((self.hi - v) / (self.hi - self.lo) * BANDS).clamp(0.0, BANDS) as u8)
            .collect();
        for (j, y) in py.clone().enumerate() {
            for (i, x) in px.clone().enumerate() {
                let b = band[j * w + i];
                let edge = (i + 1 < w && band[j * w + i + 1] != b)
                    || (j + 1 < py.len() && band[(j + 1) * w + i] != b);
                let c = if edge {
                    CONTOUR
                } else {
                    let shade = (255.0 - 120.0 * f64::from(b) / BANDS) as u8;
                    RGBColor(shade, shade, 255)
                };
                let o = (y as usize * width as usize + x as usize) * 3;
                buf[o..o + 3].copy_from_slice(&[c.0, c.1, c.2]);
            }
        }
    }
}

/// Everything that stays the same from frame to frame.
struct Scene {
    size: (u32, u32),
    background: Vec<u8>,
    panels: Vec<Panel>,
    shading: Option<Shading>,
    /// The flock's range r (m); None without a flock (no links drawn).
    r: Option<f64>,
    dim: usize,
}

impl Scene {
    fn new(loaded: &Loaded, rows: &Rows, times: &[f64]) -> AnimResult<Self> {
        let sc = &loaded.scenario;
        let planar = sc.dim == 2;
        let views = if planar { vec![PLANE] } else { vec![TOP, SIDE] };
        let size = if planar { SIZE_PLANAR } else { SIZE_3D };
        let mut points: Vec<[f64; 3]> = rows.0.iter().flat_map(|s| s.positions.clone()).collect();
        points.extend(times.iter().flat_map(|t| loaded.sources_at(*t)));
        let x = range(points.iter().map(|p| p[0]));
        let vertical: Vec<(f64, f64)> = views
            .iter()
            .map(|v| range(points.iter().map(|p| v.at(p).1)))
            .collect();
        let r = sc.flock.is_some().then(|| loaded.flock_range());
        let title = format!(
            "{}: {} agents{}{}",
            sc.name,
            sc.agents,
            r.map_or(String::new(), |r| format!(
                ", links: pairs closer than r = {r} m"
            )),
            if loaded.sources_at(0.0).is_empty() {
                ""
            } else {
                ", red x: source"
            },
        );
        let mut background = vec![255u8; size.0 as usize * size.1 as usize * 3];
        // Once to learn the plotting areas' size, once at one scale (metres per pixel) for
        // every axis, so that the lattice keeps its shape.
        let first: Vec<(Range<i32>, Range<i32>)> = draw_axes(
            &mut background,
            size,
            &title,
            &views,
            &vec![x; views.len()],
            &vertical,
        )?
        .into_iter()
        .map(|p| p.pixels)
        .collect();
        let scale = first
            .iter()
            .zip(&vertical)
            .map(|((px, py), v)| ((x.1 - x.0) / px.len() as f64).max((v.1 - v.0) / py.len() as f64))
            .fold(0.0, f64::max);
        let around = |(lo, hi): (f64, f64), pixels: usize| {
            let (c, half) = ((lo + hi) / 2.0, scale * pixels as f64 / 2.0);
            (c - half, c + half)
        };
        let xs: Vec<(f64, f64)> = first.iter().map(|(px, _)| around(x, px.len())).collect();
        let vs: Vec<(f64, f64)> = first
            .iter()
            .zip(&vertical)
            .map(|((_, py), v)| around(*v, py.len()))
            .collect();
        background.fill(255);
        let panels = draw_axes(&mut background, size, &title, &views, &xs, &vs)?;
        let shading = if planar {
            Shading::new(loaded, &panels[0], times[0])
        } else {
            None
        };
        if let Some(s) = shading.as_ref().filter(|s| !s.moving) {
            s.paint(&mut background, size.0, &panels[0], times[0]);
        }
        Ok(Scene {
            size,
            background,
            panels,
            shading,
            r,
            dim: sc.dim,
        })
    }

    /// Draws the frame at time `t` into `buf`: agents at `pos` with their `trail` (earlier
    /// frames' positions, oldest first), links, `sources`.
    fn frame(
        &self,
        buf: &mut [u8],
        t: f64,
        t_end: f64,
        pos: &[[f64; 3]],
        trail: &[Vec<[f64; 3]>],
        sources: &[[f64; 3]],
    ) -> AnimResult<()> {
        buf.copy_from_slice(&self.background);
        if let Some(s) = self.shading.as_ref().filter(|s| s.moving) {
            s.paint(buf, self.size.0, &self.panels[0], t);
        }
        let links = self.r.map(|r| links(pos, r, self.dim)).unwrap_or_default();
        let root = BitMapBackend::with_buffer(buf, self.size).into_drawing_area();
        let radius = if pos.len() > 200 { 2 } else { 4 };
        for panel in &self.panels {
            let area = root.apply_coord_spec(panel.spec.clone());
            let at = |p: &[f64; 3]| panel.view.at(p);
            for (i, p) in pos.iter().enumerate() {
                let path: Vec<(f64, f64)> = trail
                    .iter()
                    .filter_map(|f| f.get(i))
                    .chain(std::iter::once(p))
                    .filter(|q| q.iter().all(|v| v.is_finite()))
                    .map(at)
                    .collect();
                area.draw(&PathElement::new(path, palette(i).stroke_width(1)))?;
            }
            for &(i, j) in &links {
                area.draw(&PathElement::new(
                    [at(&pos[i]), at(&pos[j])],
                    BLACK.stroke_width(1),
                ))?;
            }
            for (i, p) in pos.iter().enumerate() {
                if p.iter().all(|v| v.is_finite()) {
                    area.draw(&Circle::new(at(p), radius, palette(i).filled()))?;
                    area.draw(&Circle::new(at(p), radius, BLACK.stroke_width(1)))?;
                }
            }
            for s in sources {
                area.draw(&Cross::new(at(s), 8, RED.stroke_width(3)))?;
            }
        }
        let links_text = match self.r {
            Some(_) => format!(", {} links", links.len()),
            None => String::new(),
        };
        root.draw(&Text::new(
            format!("t = {t:.1} s of {t_end:.1} s{links_text}"),
            (12, 32),
            ("sans-serif", 18),
        ))?;
        root.present()?;
        Ok(())
    }
}

/// The pairs closer than `r` (flock.fmu's links), by fmu-flock's own neighbour grid: O(N +
/// links) per frame, where pairs by brute force would be O(N^2).
fn links(pos: &[[f64; 3]], r: f64, dim: usize) -> Vec<(usize, usize)> {
    let mut grid = CellGrid::new();
    grid.build(pos, r, dim == 2);
    let mut l = Vec::new();
    grid.for_each_pair(|i, j, _, _| l.push((i.min(j), i.max(j))));
    l.sort_unstable();
    l
}

/// Titles, panels and axes into the RGB buffer; returns each panel's coordinates.
fn draw_axes(
    buf: &mut [u8],
    size: (u32, u32),
    title: &str,
    views: &[View],
    x: &[(f64, f64)],
    y: &[(f64, f64)],
) -> AnimResult<Vec<Panel>> {
    let root = BitMapBackend::with_buffer(buf, size).into_drawing_area();
    root.draw(&Text::new(title.to_string(), (12, 8), ("sans-serif", 20)))?;
    let body = root.margin(HEADER, 0, 0, 0);
    let mut panels = Vec::new();
    for (k, area) in body.split_evenly((1, views.len())).iter().enumerate() {
        let view = views[k];
        let mut chart = ChartBuilder::on(area)
            .caption(view.title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(x[k].0..x[k].1, y[k].0..y[k].1)?;
        let vertical = |v: &f64| label(if view.vertical == 2 { -v } else { *v });
        chart
            .configure_mesh()
            .x_desc("x (N) [m]")
            .y_desc(view.desc)
            .light_line_style(WHITE)
            .bold_line_style(BLACK.mix(0.15))
            .x_label_formatter(&|v| label(*v))
            .y_label_formatter(&vertical)
            .draw()?;
        panels.push(Panel {
            view,
            spec: chart.as_coord_spec().clone(),
            pixels: chart.plotting_area().get_pixel_range(),
            x: x[k],
            y: y[k],
        });
    }
    root.present()?;
    Ok(panels)
}

/// The GIF's palette index that marks a pixel unchanged since the frame before.
const UNCHANGED: u8 = 255;

/// The GIF's 255 colours: the ones the sampled frames use most, exactly. Plots have few colours
/// (white, the agents' palette, the field's bands, black, and the greys of anti-aliased text),
/// so these are exact and any rarer colour is drawn as its nearest. Written here rather than
/// with the gif crate's NeuQuant (color_quant), which trains a palette per frame: slower, and it
/// shifts the plots' colours from frame to frame.
struct Colours {
    rgb: Vec<[u8; 3]>,
    index: HashMap<[u8; 3], u8>,
}

impl Colours {
    fn of(frames: &[Vec<u8>]) -> Self {
        let mut count: HashMap<[u8; 3], u64> = HashMap::new();
        for f in frames {
            // Runs of one colour counted at once: most of a plot is long runs.
            let mut px = f.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).peekable();
            while let Some(c) = px.next() {
                let mut n = 1;
                while px.next_if_eq(&c).is_some() {
                    n += 1;
                }
                *count.entry(c).or_default() += n;
            }
        }
        let mut by_use: Vec<([u8; 3], u64)> = count.into_iter().collect();
        by_use.sort_unstable_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
        let rgb: Vec<[u8; 3]> = by_use
            .iter()
            .take(UNCHANGED as usize)
            .map(|c| c.0)
            .collect();
        let index = rgb.iter().enumerate().map(|(i, c)| (*c, i as u8)).collect();
        Colours { rgb, index }
    }

    fn index_of(&mut self, c: [u8; 3]) -> u8 {
        let rgb = &self.rgb;
        *self.index.entry(c).or_insert_with(|| {
            let d = |p: &[u8; 3]| -> i32 {
                (0..3)
                    .map(|k| (i32::from(p[k]) - i32::from(c[k])).pow(2))
                    .sum()
            };
            (0..rgb.len()).min_by_key(|&i| d(&rgb[i])).unwrap_or(0) as u8
        })
    }

    /// The global colour table: 256 entries.
    fn table(&self) -> Vec<u8> {
        let mut t: Vec<u8> = self.rgb.iter().flatten().copied().collect();
        t.resize(256 * 3, 0);
        t
    }
}

/// A GIF being written frame by frame: each frame stores the rectangle that changed.
struct Gif<W: std::io::Write> {
    encoder: gif::Encoder<W>,
    colours: Colours,
    previous: Option<Vec<u8>>,
    size: (usize, usize),
}

impl<W: std::io::Write> Gif<W> {
    fn new(w: W, size: (u32, u32), colours: Colours) -> AnimResult<Self> {
        let mut encoder = gif::Encoder::new(w, size.0 as u16, size.1 as u16, &colours.table())?;
        encoder.set_repeat(gif::Repeat::Infinite)?;
        Ok(Gif {
            encoder,
            colours,
            previous: None,
            size: (size.0 as usize, size.1 as usize),
        })
    }

    /// The rectangle (columns, rows) where `rgb` differs from the frame before; the whole frame
    /// for the first, one pixel when nothing changed.
    fn changed(&self, rgb: &[u8]) -> (Range<usize>, Range<usize>) {
        let (w, h) = self.size;
        let Some(prev) = &self.previous else {
            return (0..w, 0..h);
        };
        let row = |y: usize| y * w * 3..(y + 1) * w * 3;
        let rows: Vec<usize> = (0..h).filter(|&y| rgb[row(y)] != prev[row(y)]).collect();
        let (Some(&top), Some(&bottom)) = (rows.first(), rows.last()) else {
            return (0..1, 0..1);
        };
        let differs = |x: usize| {
            rows.iter()
                .any(|&y| rgb[row(y)][x * 3..x * 3 + 3] != prev[row(y)][x * 3..x * 3 + 3])
        };
        let left = (0..w).find(|&x| differs(x)).unwrap_or(0);
        let right = (left..w).rev().find(|&x| differs(x)).unwrap_or(left);
        (left..right + 1, top..bottom + 1)
    }

    fn push(&mut self, rgb: &[u8]) -> AnimResult<()> {
        let (xs, ys) = self.changed(rgb);
        let w = self.size.0;
        let mut pixels = Vec::with_capacity(xs.len() * ys.len());
        for y in ys.clone() {
            for x in xs.clone() {
                let o = (y * w + x) * 3;
                let c = [rgb[o], rgb[o + 1], rgb[o + 2]];
                let same = self.previous.as_ref().is_some_and(|p| p[o..o + 3] == c);
                pixels.push(if same {
                    UNCHANGED
                } else {
                    self.colours.index_of(c)
                });
            }
        }
        self.encoder.write_frame(&gif::Frame {
            delay: (100 / FPS) as u16,
            dispose: gif::DisposalMethod::Keep,
            transparent: self.previous.is_some().then_some(UNCHANGED),
            left: xs.start as u16,
            top: ys.start as u16,
            width: xs.len() as u16,
            height: ys.len() as u16,
            buffer: Cow::Owned(pixels),
            ..gif::Frame::default()
        })?;
        match &mut self.previous {
            Some(p) => p.copy_from_slice(rgb),
            None => self.previous = Some(rgb.to_vec()),
        }
        Ok(())
    }

    fn finish(self) -> AnimResult<W> {
        Ok(self.encoder.into_inner()?)
    }
}

/// Writes DIR/flock.gif from the digest's rows (through a temporary file in DIR, renamed when
/// complete: a failed animation leaves no partial flock.gif); the error names the file.
pub fn write(
    dir: &Path,
    loaded: &Loaded,
    digest: &Digest,
    stop: &dyn Fn() -> bool,
) -> AnimResult<PathBuf> {
    let path = dir.join("flock.gif");
    match write_to(&path, dir, loaded, digest, stop) {
        Ok(()) => Ok(path),
        Err(e) => Err(AnimError::File {
            path,
            source: Box::new(e),
        }),
    }
}

/// Writes the animation into a temporary file beside `path`, renamed to it when complete; an
/// error, or `stop()` (Ctrl-C) before a frame, removes it.
fn write_to(
    path: &Path,
    dir: &Path,
    loaded: &Loaded,
    digest: &Digest,
    stop: &dyn Fn() -> bool,
) -> AnimResult<()> {
    let rows = Rows(digest.history.samples().collect());
    let (Some(first), Some(last)) = (rows.0.first(), rows.0.last()) else {
        return Err(AnimError::NoRows);
    };
    let times = frame_times(first.t, last.t);
    let scene = Scene::new(loaded, &rows, &times)?;
    let render = |k: usize, buf: &mut Vec<u8>| -> AnimResult<()> {
        if stop() {
            return Err(AnimError::Interrupted);
        }
        let trail: Vec<Vec<[f64; 3]>> = (k.saturating_sub(TRAIL)..k)
            .map(|j| rows.at(times[j]))
            .collect();
        let t = times[k];
        scene.frame(buf, t, last.t, &rows.at(t), &trail, &loaded.sources_at(t))
    };
    let empty = || vec![0u8; scene.background.len()];
    // The palette from the background and every 16th frame.
    let mut samples = vec![scene.background.clone()];
    for k in (0..FRAMES).step_by(16).chain(std::iter::once(FRAMES - 1)) {
        let mut buf = empty();
        render(k, &mut buf)?;
        samples.push(buf);
    }
    let colours = Colours::of(&samples);
    drop(samples);
    let tmp = tempfile::NamedTempFile::new_in(dir)?;
    let _partial = crate::interrupt::Partial::new(tmp.path());
    let mut gif = Gif::new(std::io::BufWriter::new(tmp.as_file()), scene.size, colours)?;
    let mut buf = empty();
    for k in 0..FRAMES {
        render(k, &mut buf)?;
        gif.push(&buf)?;
    }
    gif.finish()?.flush()?;
    #[cfg(unix)]
    {
        // As the plots: readable by all (a temporary file is made for its owner only).
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644))?;
    }
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_span_the_run_evenly_at_the_stated_rate() {
        assert_eq!(FRAMES as u32, FPS * SECONDS);
        assert!((10..=20).contains(&SECONDS));
        let t = frame_times(2.0, 602.0);
        assert_eq!((t.len(), t[0], t[FRAMES - 1]), (FRAMES, 2.0, 602.0));
        let gaps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(
            gaps.iter()
                .all(|g| (g - 600.0 / (FRAMES - 1) as f64).abs() < 1e-9)
        );
    }

    fn sample(t: f64, x: f64) -> Sample {
        Sample {
            t,
            positions: vec![[x, 2.0 * x, -x]],
            lambda2: f64::NAN,
            track_error: f64::NAN,
        }
    }

    #[test]
    fn positions_between_rows_are_linear_and_held_outside() {
        let (a, b, c) = (sample(0.0, 0.0), sample(1.0, 10.0), sample(3.0, 20.0));
        let rows = Rows(vec![&a, &b, &c]);
        assert_eq!(rows.at(0.25), vec![[2.5, 5.0, -2.5]]);
        assert_eq!(rows.at(2.0), vec![[15.0, 30.0, -15.0]]);
        assert_eq!(rows.at(1.0), vec![[10.0, 20.0, -10.0]]);
        assert_eq!(rows.at(-1.0), vec![[0.0, 0.0, 0.0]]);
        assert_eq!(rows.at(3.0), vec![[20.0, 40.0, -20.0]]);
        assert_eq!(rows.at(9.0), vec![[20.0, 40.0, -20.0]]);
    }

    #[test]
    fn links_are_the_pairs_closer_than_r() {
        // A brute-force count over random points, in 3D and in the plane (z ignored).
        let mut s = 12345u64;
        let mut u = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let pos: Vec<[f64; 3]> = (0..300)
            .map(|_| [40.0 * u() - 20.0, 40.0 * u() - 20.0, 20.0 * u() - 10.0])
            .collect();
        for dim in [2, 3] {
            let mut brute = Vec::new();
            for i in 0..pos.len() {
                for j in i + 1..pos.len() {
                    if crate::swarm_geometry::dist(&pos[i], &pos[j], dim) < 4.0 {
                        brute.push((i, j));
                    }
                }
            }
            assert!(brute.len() > 100, "dim {dim}: {} pairs", brute.len());
            assert_eq!(links(&pos, 4.0, dim), brute, "dim {dim}");
        }
    }

    #[test]
    fn gif_frames_store_only_what_changed_and_decode_back() {
        let size = (6u32, 4u32);
        let white = vec![255u8; 6 * 4 * 3];
        let mut dot = white.clone();
        dot[(2 * 6 + 3) * 3..(2 * 6 + 3) * 3 + 3].copy_from_slice(&[200, 0, 0]);
        let colours = Colours::of(&[white.clone(), dot.clone()]);
        let mut g = Gif::new(Vec::new(), size, colours).unwrap();
        assert_eq!(g.changed(&white), (0..6, 0..4));
        g.push(&white).unwrap();
        assert_eq!(g.changed(&dot), (3..4, 2..3));
        g.push(&dot).unwrap();
        assert_eq!(g.changed(&dot), (0..1, 0..1));
        g.push(&dot).unwrap();
        let bytes = g.finish().unwrap();
        // Decoded with the gif crate's own decoder into full RGBA frames.
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::RGBA);
        let mut d = opts.read_info(bytes.as_slice()).unwrap();
        let mut frames = Vec::new();
        while let Some(f) = d.read_next_frame().unwrap() {
            frames.push((f.left, f.top, f.width, f.height, f.delay, f.buffer.to_vec()));
        }
        let white_rgba: Vec<u8> = [255u8; 4].repeat(24);
        assert_eq!(
            frames,
            vec![
                (0, 0, 6, 4, 10, white_rgba),
                (3, 2, 1, 1, 10, vec![200, 0, 0, 255]),
                // Unchanged: one transparent pixel.
                (0, 0, 1, 1, 10, vec![0, 0, 0, 0]),
            ]
        );
    }

    #[test]
    fn the_palette_keeps_the_most_used_colours_exactly_and_maps_others_to_the_nearest() {
        // 300 colours: the 255 most used become the palette; a rarer one maps to its nearest.
        let mut frame = Vec::new();
        for i in 0..300u32 {
            let c = [(i % 256) as u8, (i / 256) as u8 * 100, 7];
            for _ in 0..(1000 - i) {
                frame.extend_from_slice(&c);
            }
        }
        let mut colours = Colours::of(&[frame]);
        assert_eq!(colours.rgb.len(), 255);
        for i in 0..255u32 {
            assert_eq!(colours.index_of([i as u8, 0, 7]), i as u8);
        }
        // (40, 100, 7) is among the rarest, not kept: drawn as (40, 0, 7), 100 away (every
        // other kept colour is farther).
        assert_eq!(colours.index_of([40, 100, 7]), 40);
        assert_eq!(colours.index_of([255, 0, 7]), 254);
        assert_eq!(colours.table().len(), 768);
    }
}
