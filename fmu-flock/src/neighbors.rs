//! O(N) neighbour search: a uniform cell grid (cells of the interaction range) addressed by
//! spatial hashing.
//!
//! Every agent falls in the cell `floor(x / cell)`; any pair closer than `cell` lies in the same
//! or in adjacent cells. Cells are hashed into a table of `>= 2N` buckets and the agents are
//! counting-sorted by bucket, so building costs O(N) whatever the extent of the swarm (a dense
//! bounding-box grid would cost O(volume) for a spread-out swarm, e.g. two distant groups).
//! Two cells may share a bucket; every candidate is therefore checked against its own cell key,
//! which also guarantees that each pair is reported exactly once. The forces summed over these
//! pairs are the brute-force sums (tested to 1e-12 at N = 500).

/// Offsets of the "forward" half of the 3x3x3 stencil: the pair (cell, cell + o) for `o` in this
/// list, together with pairs inside one cell, visits every pair of adjacent cells once.
const HALF_STENCIL_3D: [[i64; 3]; 13] = [
    [1, 0, 0],
    [-1, 1, 0],
    [0, 1, 0],
    [1, 1, 0],
    [-1, -1, 1],
    [0, -1, 1],
    [1, -1, 1],
    [-1, 0, 1],
    [0, 0, 1],
    [1, 0, 1],
    [-1, 1, 1],
    [0, 1, 1],
    [1, 1, 1],
];

/// The planar half stencil (z offset 0).
const HALF_STENCIL_2D: [[i64; 3]; 4] = [[1, 0, 0], [-1, 1, 0], [0, 1, 0], [1, 1, 0]];

/// Difference `b - a`, with the z component dropped in planar mode.
#[inline]
pub fn diff(a: &[f64; 3], b: &[f64; 3], planar: bool) -> [f64; 3] {
    [
        b[0] - a[0],
        b[1] - a[1],
        if planar { 0.0 } else { b[2] - a[2] },
    ]
}

#[inline]
fn norm2(z: &[f64; 3]) -> f64 {
    z[0] * z[0] + z[1] * z[1] + z[2] * z[2]
}

/// How cells map to buckets.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
enum Layout {
    /// Not built yet.
    #[default]
    Empty,
    /// One bucket per cell of the bounding box (`dims` cells per axis), x fastest (raster
    /// order): used when the box holds at most `DENSE_CELLS_PER_AGENT * N` cells, i.e. for any
    /// compact swarm. Agents are then sorted spatially and any run of cells along x within one
    /// (y, z) row is one contiguous range of slots; walking the rows gives each agent's row
    /// without storing a key per agent.
    ///
    /// Cells are `cell` wide in y and z but `cell / fine` in x, so that the searched run of a
    /// row follows the agent's window `x +- cell` (2 + 1/fine cells on average) instead of
    /// three whole cells: a third fewer candidates for the same 5 rows per agent. (Half cells
    /// in all three axes cut the candidates further but visit 13 rows per agent, which was
    /// measured slower: 183 us against 133 us per step at N = 1000.)
    Dense {
        dims: [usize; 3],
        fine: usize,
        /// First x cell of the box (in x cells of `cell / fine`).
        origin_x: f64,
    },
    /// Hashed cells (`>= 2N` buckets), O(N) whatever the extent of the swarm.
    Hashed { mask: u64 },
}

/// Largest ratio of bounding-box cells to agents for the dense layout (memory O(N) either way).
const DENSE_CELLS_PER_AGENT: i64 = 8;

/// Sub-division of the x axis for the dense layout (see [`Layout::Dense`]); a box too large
/// for it is tried with `fine = 1` before falling back to hashing.
const FINE_X: usize = 8;

/// Rounding allowance (relative to the coordinate, in x cells) of a search window: far above
/// the few ulp by which a window and the keys can disagree, so that no partner is missed; a
/// wider window costs at most a candidate.
const SLACK: f64 = 1e-9;

/// Pairs per chunk of [`CellGrid::for_each_pair_chunk`]: long enough for the kernels to
/// vectorise, short enough to stay in L1.
pub const PAIR_CHUNK: usize = 512;

/// The forward half of the 8 rows (dy, dz) adjacent to a cell's own row in a dense grid:
/// with the rest of the own row it visits every pair of adjacent cells once.
const FORWARD_ROWS: [[i64; 2]; 4] = [[1, 0], [-1, 1], [0, 1], [1, 1]];

/// A chunk of neighbour pairs (structure of arrays; entries `0..len` are valid). Segment
/// `(si, end)` of `seg` (entries from the previous segment's end to `end`) holds the pairs of
/// slot `si`: slots `slot[k]` with `z2[k] = |x_slot - x_si|^2 < cell^2` (z ignored in planar
/// mode). `g` and `a` are per-pair scratch for the caller.
#[derive(Debug, Clone, Default)]
pub struct NeighbourBatch {
    /// Number of valid entries.
    pub len: usize,
    /// `(slot, end)` segments.
    pub seg: Vec<(u32, u32)>,
    /// Neighbour slots.
    pub slot: Vec<u32>,
    /// Squared distances.
    pub z2: Vec<f64>,
    /// Caller scratch.
    pub g: Vec<f64>,
    /// Caller scratch.
    pub a: Vec<f64>,
}

impl NeighbourBatch {
    fn reserve_total(&mut self, need: usize) {
        if self.slot.len() < need {
            let m = need.max(2 * self.slot.len()).max(64);
            self.slot.resize(m, 0);
            for v in [&mut self.z2, &mut self.g, &mut self.a] {
                v.resize(m, 0.0);
            }
        }
    }

    /// Append the candidates `range` of `pos` around `xi`, keeping those closer than
    /// `sqrt(cut2)`. Branch-free: every candidate is written, the count advances only for hits.
    /// The caller has reserved room for every candidate.
    #[inline(always)]
    fn gather(
        &mut self,
        pos: &[[f64; 3]],
        range: std::ops::Range<usize>,
        xi: &[f64; 3],
        cut2: f64,
        planar: bool,
    ) {
        let mut c = self.len;
        let first = range.start;
        for (sj, p) in pos[range].iter().enumerate() {
            let z = diff(xi, p, planar);
            self.slot[c] = (first + sj) as u32;
            let z2 = norm2(&z);
            self.z2[c] = z2;
            c += usize::from(z2 < cut2);
        }
        self.len = c;
    }
}

/// Reusable cell grid (the buffers survive between steps so a step allocates nothing).
#[derive(Debug, Clone, Default)]
pub struct CellGrid {
    cell: f64,
    /// `fine / cell`: x times this, floored, is an agent's x cell in a dense grid.
    inv_x: f64,
    planar: bool,
    layout: Layout,
    /// `start[b]..start[b+1]` are the slots of bucket `b`.
    start: Vec<u32>,
    /// Agent index of each slot.
    agent: Vec<u32>,
    /// Position of each slot (copied for locality).
    pos: Vec<[f64; 3]>,
    /// Cell key of each slot, hashed layout only (there a bucket may hold several cells, so
    /// every candidate is checked against its own key).
    key: Vec<[i64; 3]>,
    /// Scratch for the counting sort (kept so that a build allocates nothing): the cell key
    /// and the bucket of each agent.
    key_tmp: Vec<[i64; 3]>,
    own_bucket: Vec<u32>,
    /// Scratch for callers that work in slot order (see [`CellGrid::take_scratch`]).
    scratch: (Vec<[f64; 3]>, Vec<[f64; 3]>),
    batch: NeighbourBatch,
}

/// `t.floor() as i64` without the libm call (baseline x86-64 has no rounding instruction):
/// the cast truncates and saturates, one is subtracted below a negative non-integer. Equal to
/// the saturating `floor` cast for every input, NaN (0) and infinities included.
#[inline]
fn floor_i64(t: f64) -> i64 {
    let i = t as i64;
    i.saturating_sub(i64::from(t < i as f64))
}

#[inline]
fn hash(k: &[i64; 3]) -> u64 {
    let h = (k[0] as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (k[1] as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (k[2] as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
    h ^ (h >> 29)
}

impl CellGrid {
    /// Empty grid; call [`CellGrid::build`] before querying.
    pub fn new() -> Self {
        Self::default()
    }

    /// True when the last build used the dense (bounding-box) layout.
    pub fn is_dense(&self) -> bool {
        matches!(self.layout, Layout::Dense { .. })
    }

    /// Sub-division of the x cells of a dense layout (None when hashed).
    #[cfg(test)]
    fn fine(&self) -> Option<usize> {
        match self.layout {
            Layout::Dense { fine, .. } => Some(fine),
            _ => None,
        }
    }

    /// Bucket of a cell key in the hashed layout.
    #[inline]
    fn hashed_bucket(&self, k: &[i64; 3]) -> usize {
        match self.layout {
            Layout::Hashed { mask } => (hash(k) & mask) as usize,
            _ => unreachable!("hashed layout only"),
        }
    }

    /// Sort `positions` into cells of edge `cell` (> 0). In planar mode z is ignored.
    pub fn build(&mut self, positions: &[[f64; 3]], cell: f64, planar: bool) {
        let n = positions.len();
        self.cell = cell;
        self.planar = planar;
        let inv = 1.0 / cell;
        let limit = (DENSE_CELLS_PER_AGENT * n as i64 + 64) as f64;
        let mut own = std::mem::take(&mut self.own_bucket);
        own.clear();
        let mut keys = std::mem::take(&mut self.key_tmp);
        keys.clear();
        // Bounding box of the finite coordinates (`min`/`max` skip NaN).
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for x in positions {
            for a in 0..3 {
                lo[a] = lo[a].min(x[a]);
                hi[a] = hi[a].max(x[a]);
            }
        }
        for a in 0..3 {
            if (planar && a == 2) || lo[a] > hi[a] {
                // Planar, or only NaN on this axis: one layer of cells.
                (lo[a], hi[a]) = (0.0, 0.0);
            }
        }
        // Dense with fine x cells, else dense with cubic cells; a swarm too spread out for
        // either (or with infinite coordinates) is hashed.
        let mut buckets = None;
        for fine in [FINE_X, 1] {
            self.inv_x = fine as f64 * inv;
            let scale = [self.inv_x, inv, inv];
            // First cell and number of cells per axis (as floats: an extent too large for
            // the dense layout must not overflow on its way to the test).
            let origin: [f64; 3] = std::array::from_fn(|a| (lo[a] * scale[a]).floor());
            let dims: [f64; 3] = std::array::from_fn(|a| {
                let d = (hi[a] * scale[a]).floor() - origin[a] + 1.0;
                if d.is_nan() { 1.0 } else { d }
            });
            if n == 0 || dims.iter().product::<f64>() > limit {
                continue;
            }
            let d = dims.map(|d| d as usize);
            self.layout = Layout::Dense {
                dims: d,
                fine,
                origin_x: origin[0],
            };
            // Cell index per axis: the truncating cast is the floor for the non-negative
            // offsets of finite coordinates and gives 0 for NaN; the clamp keeps rounding at
            // the far face inside the box.
            let cell_of = |x: f64, a: usize| ((x * scale[a] - origin[a]) as usize).min(d[a] - 1);
            own.extend(positions.iter().map(|x| {
                let z = if planar { 0 } else { cell_of(x[2], 2) };
                ((z * d[1] + cell_of(x[1], 1)) * d[0] + cell_of(x[0], 0)) as u32
            }));
            buckets = Some(d[0] * d[1] * d[2]);
            break;
        }
        let buckets = buckets.unwrap_or_else(|| {
            let b = (2 * n).next_power_of_two().max(16);
            self.layout = Layout::Hashed { mask: b as u64 - 1 };
            // Float-to-int casts saturate (and map NaN to 0), so no position can make this
            // panic.
            keys.extend(positions.iter().map(|x| {
                [
                    floor_i64(x[0] * inv),
                    floor_i64(x[1] * inv),
                    if planar { 0 } else { floor_i64(x[2] * inv) },
                ]
            }));
            own.extend(keys.iter().map(|k| self.hashed_bucket(k) as u32));
            b
        });
        // Counting sort: count into start[b], make start[b] the end of bucket b, then fill
        // backwards, which leaves start[b] at the bucket's first slot (no restoring pass) and
        // keeps input order within a bucket.
        self.start.clear();
        self.start.resize(buckets + 1, 0);
        for &b in &own {
            self.start[b as usize] += 1;
        }
        let mut end = 0;
        for s in &mut self.start[..buckets] {
            end += *s;
            *s = end;
        }
        self.start[buckets] = n as u32;
        self.agent.resize(n, 0);
        self.pos.resize(n, [0.0; 3]);
        for (i, (x, &b)) in positions.iter().zip(&own).enumerate().rev() {
            let cursor = &mut self.start[b as usize];
            *cursor -= 1;
            let slot = *cursor as usize;
            self.agent[slot] = i as u32;
            self.pos[slot] = *x;
        }
        self.key.clear();
        if !self.is_dense() {
            self.key
                .extend(self.agent.iter().map(|&i| keys[i as usize]));
        }
        self.key_tmp = keys;
        self.own_bucket = own;
    }

    /// Agent index of every slot (slots are the grid's internal, spatially sorted order).
    pub fn slot_agents(&self) -> &[u32] {
        &self.agent
    }

    /// Two scratch buffers of `N` vectors for slot-ordered work (return them with
    /// [`CellGrid::put_scratch`] to reuse the allocation).
    pub fn take_scratch(&mut self) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
        std::mem::take(&mut self.scratch)
    }

    /// Give the scratch buffers back.
    pub fn put_scratch(&mut self, s: (Vec<[f64; 3]>, Vec<[f64; 3]>)) {
        self.scratch = s;
    }

    /// Walk the agents of a dense grid row by row: `f(si, own_end, rows)` for the agent at
    /// slot `si`, to be paired with the slots `si + 1..own_end` (the rest of its own row up to
    /// `cell` ahead in x) and with the slot ranges `rows` of the forward adjacent rows (see
    /// [`FORWARD_ROWS`]; empty outside the grid), each the run of x cells within `cell` of the
    /// agent. Every unordered pair closer than `cell` is thus searched exactly once.
    #[inline(always)]
    fn dense_walk(
        &self,
        dims: [usize; 3],
        fine: usize,
        origin_x: f64,
        mut f: impl FnMut(usize, usize, &[(usize, usize); 4]),
    ) {
        let start = &self.start;
        let [nx, ny, nz] = dims;
        for z in 0..nz {
            for y in 0..ny {
                let row = (z * ny + y) * nx;
                let (r0, r1) = (start[row] as usize, start[row + nx] as usize);
                if r0 == r1 {
                    continue;
                }
                // Bucket of x cell 0 of each forward row, None outside the grid.
                let bases = FORWARD_ROWS.map(|[dy, dz]| {
                    let (yy, zz) = (y as i64 + dy, z + dz as usize);
                    (yy >= 0 && (yy as usize) < ny && zz < nz).then(|| (zz * ny + yy as usize) * nx)
                });
                for si in r0..r1 {
                    // The agent's x in x cells from the box, then the first and last x cell
                    // within `cell` (`fine` x cells) of it. The truncating cast agrees with the
                    // floor after clamping to 0 and saturates, NaN giving 0, so the range stays
                    // valid for any position.
                    let u = self.pos[si][0] * self.inv_x;
                    let ux = u - origin_x;
                    let w = fine as f64 + SLACK * (fine as f64 + u.abs());
                    let lo = ((ux - w) as i64).clamp(0, nx as i64 - 1) as usize;
                    let hi = ((ux + w) as i64).clamp(0, nx as i64 - 1) as usize;
                    let own_end = (start[row + hi + 1] as usize).max(si + 1);
                    let rows = bases.map(|b| match b {
                        Some(b) => (start[b + lo] as usize, start[b + hi + 1] as usize),
                        None => (0, 0),
                    });
                    f(si, own_end, &rows);
                }
            }
        }
    }

    /// Call `f(slot_positions, chunk)` for chunks of about [`PAIR_CHUNK`] pairs until every
    /// unordered pair closer than the cell size has appeared exactly once. The same pairs as [`CellGrid::for_each_pair_slots`], found
    /// with branch-free candidate filtering so the caller can process them as arrays.
    pub fn for_each_pair_chunk(&mut self, mut f: impl FnMut(&[[f64; 3]], &mut NeighbourBatch)) {
        let mut batch = std::mem::take(&mut self.batch);
        let cut2 = self.cell * self.cell;
        let planar = self.planar;
        let pos = &self.pos;
        match self.layout {
            Layout::Empty => {}
            Layout::Dense {
                dims,
                fine,
                origin_x,
            } => {
                self.dense_walk(dims, fine, origin_x, |si, own_end, rows| {
                    // Copies the candidate loops keep in registers (through the captures they
                    // are reloaded per candidate).
                    let (cut2, planar) = (cut2, planar);
                    let row_len: usize = rows.iter().map(|r| r.1 - r.0).sum();
                    batch.reserve_total(batch.len + row_len + own_end - si);
                    let xi = pos[si];
                    batch.gather(pos, si + 1..own_end, &xi, cut2, planar);
                    for &(first, last) in rows {
                        batch.gather(pos, first..last, &xi, cut2, planar);
                    }
                    batch.seg.push((si as u32, batch.len as u32));
                    if batch.len >= PAIR_CHUNK {
                        f(pos, &mut batch);
                        batch.len = 0;
                        batch.seg.clear();
                    }
                });
            }
            Layout::Hashed { .. } => {
                // Rare (very spread-out swarms): collect through the generic pair visitor.
                self.for_each_pair_slots(|si, sj, _, z2| {
                    let c = batch.len;
                    batch.reserve_total(c + 1);
                    batch.slot[c] = sj as u32;
                    batch.z2[c] = z2;
                    batch.len += 1;
                    match batch.seg.last_mut() {
                        Some(last) if last.0 == si as u32 => last.1 = batch.len as u32,
                        _ => batch.seg.push((si as u32, batch.len as u32)),
                    }
                    if batch.len >= PAIR_CHUNK {
                        f(pos, &mut batch);
                        batch.len = 0;
                        batch.seg.clear();
                    }
                });
            }
        }
        if batch.len > 0 {
            f(pos, &mut batch);
        }
        batch.len = 0;
        batch.seg.clear();
        self.batch = batch;
    }

    /// Call `f(i, j, z, |z|^2)` once for every unordered pair closer than the cell size, with
    /// `z = x_j - x_i` (z component zero in planar mode). Pair order is unspecified.
    pub fn for_each_pair(&self, mut f: impl FnMut(usize, usize, [f64; 3], f64)) {
        let agent = &self.agent;
        self.for_each_pair_slots(|si, sj, z, z2| f(agent[si] as usize, agent[sj] as usize, z, z2));
    }

    /// As [`CellGrid::for_each_pair`], with slot indices instead of agent indices.
    pub fn for_each_pair_slots(&self, mut f: impl FnMut(usize, usize, [f64; 3], f64)) {
        let cut2 = self.cell * self.cell;
        let planar = self.planar;
        let pos = &self.pos;
        let mut visit = |si: usize, range: std::ops::Range<usize>, check: Option<&[i64; 3]>| {
            let xi = pos[si];
            for sj in range {
                if let Some(k) = check
                    && self.key[sj] != *k
                {
                    continue;
                }
                let z = diff(&xi, &pos[sj], planar);
                let z2 = norm2(&z);
                if z2 < cut2 {
                    f(si, sj, z, z2);
                }
            }
        };
        match self.layout {
            Layout::Empty => {}
            Layout::Dense {
                dims,
                fine,
                origin_x,
            } => {
                self.dense_walk(dims, fine, origin_x, |si, own_end, rows| {
                    visit(si, si + 1..own_end, None);
                    for &(first, last) in rows {
                        visit(si, first..last, None);
                    }
                });
            }
            Layout::Hashed { .. } => {
                let stencil: &[[i64; 3]] = if planar {
                    &HALF_STENCIL_2D
                } else {
                    &HALF_STENCIL_3D
                };
                for si in 0..pos.len() {
                    let ki = self.key[si];
                    // Same cell: later slots of the same bucket only, so each pair appears once.
                    let b = self.hashed_bucket(&ki);
                    visit(si, si + 1..self.start[b + 1] as usize, Some(&ki));
                    for o in stencil {
                        let kj = [ki[0] + o[0], ki[1] + o[1], ki[2] + o[2]];
                        let b = self.hashed_bucket(&kj);
                        visit(
                            si,
                            self.start[b] as usize..self.start[b + 1] as usize,
                            Some(&kj),
                        );
                    }
                }
            }
        }
    }
}

/// The O(N^2) reference: every unordered pair with `i < j` closer than `cutoff`.
pub fn brute_force_pairs(
    positions: &[[f64; 3]],
    cutoff: f64,
    planar: bool,
    mut f: impl FnMut(usize, usize, [f64; 3], f64),
) {
    let cut2 = cutoff * cutoff;
    for i in 0..positions.len() {
        for j in i + 1..positions.len() {
            let z = diff(&positions[i], &positions[j], planar);
            let z2 = norm2(&z);
            if z2 < cut2 {
                f(i, j, z, z2);
            }
        }
    }
}

/// Smallest pairwise Euclidean distance (z ignored in planar mode), exact, in O(N) for any
/// swarm whose nearest pair is within `cell`; otherwise the cell is doubled until a pair is
/// found (each pass is O(N + pairs within the cell), and packing bounds those pairs).
/// `None` for fewer than two agents.
pub fn min_distance(
    grid: &mut CellGrid,
    positions: &[[f64; 3]],
    cell: f64,
    planar: bool,
) -> Option<f64> {
    if positions.len() < 2 {
        return None;
    }
    let mut c = cell;
    loop {
        grid.build(positions, c, planar);
        let mut best = f64::INFINITY;
        grid.for_each_pair(|_, _, _, z2| best = best.min(z2));
        if best.is_finite() {
            return Some(best.sqrt());
        }
        if !c.is_finite() {
            // Non-finite positions: no finite distance exists.
            return Some(f64::NAN);
        }
        c *= 2.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng, rngs::StdRng};

    fn random(n: usize, side: f64, seed: u64) -> Vec<[f64; 3]> {
        let mut rng = StdRng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                [
                    rng.random_range(-side..side),
                    rng.random_range(-side..side),
                    rng.random_range(-side..side),
                ]
            })
            .collect()
    }

    fn sorted_pairs(pos: &[[f64; 3]], planar: bool, grid: bool) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        let mut push = |i: usize, j: usize, _: [f64; 3], _: f64| out.push((i.min(j), i.max(j)));
        if grid {
            let mut g = CellGrid::new();
            g.build(pos, 8.4, planar);
            g.for_each_pair(&mut push);
        } else {
            brute_force_pairs(pos, 8.4, planar, &mut push);
        }
        out.sort_unstable();
        out
    }

    #[test]
    fn grid_finds_exactly_the_brute_force_pairs() {
        for (seed, planar) in [(1, false), (2, true), (3, false)] {
            // Negative coordinates and cells straddling zero are covered by the symmetric box.
            let pos = random(700, 40.0, seed);
            let g = sorted_pairs(&pos, planar, true);
            let b = sorted_pairs(&pos, planar, false);
            assert!(b.len() > 500, "test must exercise many pairs: {}", b.len());
            assert_eq!(g, b);
        }
    }

    #[test]
    fn fine_x_windows_find_exactly_the_brute_force_pairs() {
        // A compact swarm (fine x cells) and a wider one (cubic cells), 3D and planar.
        for (side, planar, fine) in [
            (25.0, false, 8),
            (25.0, true, 8),
            (40.0, false, 1),
            (150.0, true, 1),
        ] {
            let pos = random(700, side, 11);
            let mut g = CellGrid::new();
            g.build(&pos, 8.4, planar);
            assert_eq!(g.fine(), Some(fine));
            let b = sorted_pairs(&pos, planar, false);
            assert!(b.len() > 300, "{}", b.len());
            assert_eq!(sorted_pairs(&pos, planar, true), b);
        }
        // Agents on cell boundaries and at distances of the cell itself, a hair below and above
        // (exactly 8.4 is no pair), where a window that rounded the wrong way would miss pairs.
        let c = 8.4f64;
        let mut pos = Vec::new();
        for i in -6..6 {
            for j in -2..2 {
                for k in -2..2 {
                    let (x, y, z) = (i as f64 * c / 8.0, j as f64 * c, k as f64 * c);
                    pos.push([x, y, z]);
                    pos.push([x + c * (1.0 - 1e-15), y, z]);
                    pos.push([x, y + c * (1.0 + 1e-15), z - c * 0.5]);
                }
            }
        }
        let mut g = CellGrid::new();
        g.build(&pos, c, false);
        assert_eq!(g.fine(), Some(8));
        let b = sorted_pairs(&pos, false, false);
        assert!(b.len() > 1000, "{}", b.len());
        assert_eq!(sorted_pairs(&pos, false, true), b);
    }

    #[test]
    fn non_finite_positions_pair_with_nothing_and_do_not_panic() {
        let nan = f64::NAN;
        for (bad, dense) in [([nan, 1.0, 2.0], true), ([f64::INFINITY, nan, 0.0], false)] {
            let mut pos = random(300, 25.0, 12);
            pos.extend([bad, [nan; 3], bad]);
            for planar in [false, true] {
                let mut g = CellGrid::new();
                g.build(&pos, 8.4, planar);
                assert_eq!(g.is_dense(), dense);
                let b = sorted_pairs(&pos, planar, false);
                assert!(b.iter().all(|&(_, j)| j < 300));
                assert_eq!(sorted_pairs(&pos, planar, true), b);
            }
        }
    }

    #[test]
    fn dense_and_hashed_layouts_find_the_same_pairs() {
        // Two compact clusters 10 km apart: the bounding box is huge, so the grid hashes.
        let mut pos = random(300, 30.0, 7);
        pos.extend(
            random(300, 30.0, 8)
                .into_iter()
                .map(|x| [x[0] + 1e4, x[1], x[2] - 1e4]),
        );
        let mut g = CellGrid::new();
        g.build(&pos, 8.4, false);
        assert!(!g.is_dense());
        assert_eq!(
            sorted_pairs(&pos, false, true),
            sorted_pairs(&pos, false, false)
        );
        g.build(&pos[..300], 8.4, false);
        assert!(g.is_dense());
        // Planar mode with different depths: z must not matter.
        assert_eq!(
            sorted_pairs(&pos, true, true),
            sorted_pairs(&pos, true, false)
        );
    }

    #[test]
    fn neighbour_batches_hold_exactly_the_brute_force_pairs() {
        // Dense (one cluster) and hashed (two distant clusters), 3D and planar.
        let mut far = random(300, 30.0, 7);
        far.extend(
            random(300, 30.0, 8)
                .into_iter()
                .map(|x| [x[0] + 1e4, x[1], x[2] - 1e4]),
        );
        for (pos, planar, dense) in [
            (random(700, 40.0, 1), false, true),
            (random(700, 40.0, 2), true, true),
            (far.clone(), false, false),
            (far, true, false),
        ] {
            let mut g = CellGrid::new();
            g.build(&pos, 8.4, planar);
            assert_eq!(g.is_dense(), dense);
            let agents = g.slot_agents().to_vec();
            let mut got = Vec::new();
            g.for_each_pair_chunk(|xs, b| {
                let mut k0 = 0;
                let pairs = b.seg.iter().flat_map(|&(si, end)| {
                    let r = k0..end as usize;
                    k0 = end as usize;
                    r.map(move |k| (si as usize, k))
                });
                let pairs: Vec<_> = pairs.collect();
                assert_eq!(pairs.len(), b.len);
                for (si, k) in pairs {
                    let sj = b.slot[k] as usize;
                    let z = diff(&xs[si], &xs[sj], planar);
                    assert_eq!(b.z2[k], norm2(&z));
                    let (i, j) = (agents[si] as usize, agents[sj] as usize);
                    got.push((i.min(j), i.max(j)));
                }
            });
            got.sort_unstable();
            assert_eq!(got, sorted_pairs(&pos, planar, false));
        }
    }

    #[test]
    fn floor_without_libm_is_floor() {
        for t in [
            0.0,
            -0.0,
            0.5,
            -0.5,
            -1.0,
            1.0,
            -1.5,
            2.999_999_999,
            -2.000_000_001,
            1e300,
            -1e300,
            9.3e18,
            -9.3e18,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
        ] {
            assert_eq!(floor_i64(t), t.floor() as i64, "{t}");
        }
    }

    #[test]
    fn min_distance_is_exact_even_for_sparse_swarms() {
        let mut grid = CellGrid::new();
        for (side, seed) in [(20.0, 4), (5000.0, 5)] {
            let pos = random(300, side, seed);
            let mut brute = f64::INFINITY;
            brute_force_pairs(&pos, f64::INFINITY, false, |_, _, _, z2| {
                brute = brute.min(z2)
            });
            let got = min_distance(&mut grid, &pos, 8.4, false).unwrap();
            assert_eq!(got, brute.sqrt());
        }
        assert_eq!(min_distance(&mut grid, &[[0.0; 3]], 8.4, false), None);
    }
}
