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
    /// One bucket per cell of the bounding box, x fastest (raster order): used when the box
    /// holds at most `DENSE_CELLS_PER_AGENT * N` cells, i.e. for any compact swarm. Agents are
    /// then sorted spatially, and the three cells `x-1..x+1` of a stencil row are one contiguous
    /// range of slots.
    ///
    /// Cells are `cell / reach` wide and the stencil reaches `reach` cells each way. `reach = 2`
    /// cuts the candidate volume from 27 r^3 to 15.6 r^3, but with branch-free candidate
    /// filtering a candidate costs less than the extra rows (13 instead of 5 per agent): measured
    /// 183 us against 133 us per step at N = 1000, so [`DENSE_REACH`] is 1.
    Dense {
        origin: [i64; 3],
        dims: [i64; 3],
        reach: i64,
    },
    /// Hashed cells (`>= 2N` buckets), O(N) whatever the extent of the swarm.
    Hashed { mask: u64 },
}

/// Largest ratio of bounding-box cells to agents for the dense layout (memory O(N) either way).
const DENSE_CELLS_PER_AGENT: i64 = 8;

/// Sub-division of the interaction range for the dense layout (cells of `cell / DENSE_REACH`).
const DENSE_REACH: i64 = 1;

/// Pairs per chunk of [`CellGrid::for_each_pair_chunk`]: long enough for the kernels to
/// vectorise, short enough to stay in L1.
pub const PAIR_CHUNK: usize = 512;

/// Stencil rows of the forward half at `DENSE_REACH`.
const MAX_ROWS: usize = (1 + 2 * DENSE_REACH * (DENSE_REACH + 1)) as usize;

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
    planar: bool,
    layout: Layout,
    /// `start[b]..start[b+1]` are the slots of bucket `b`.
    start: Vec<u32>,
    /// Agent index of each slot.
    agent: Vec<u32>,
    /// Position and cell key of each slot (copied for locality).
    pos: Vec<[f64; 3]>,
    key: Vec<[i64; 3]>,
    /// Scratch for the counting sort (kept so that a build allocates nothing).
    key_tmp: Vec<[i64; 3]>,
    /// Scratch: bucket of each agent during the sort.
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

    /// Bucket of a cell key, `None` outside a dense grid.
    #[inline]
    fn bucket(&self, k: &[i64; 3]) -> Option<usize> {
        match self.layout {
            Layout::Dense { origin, dims, .. } => {
                let r = [k[0] - origin[0], k[1] - origin[1], k[2] - origin[2]];
                if (0..3).all(|a| r[a] >= 0 && r[a] < dims[a]) {
                    Some(((r[2] * dims[1] + r[1]) * dims[0] + r[0]) as usize)
                } else {
                    None
                }
            }
            Layout::Hashed { mask } => Some((hash(k) & mask) as usize),
            Layout::Empty => None,
        }
    }

    /// Sort `positions` into cells of edge `cell` (> 0). In planar mode z is ignored.
    pub fn build(&mut self, positions: &[[f64; 3]], cell: f64, planar: bool) {
        let n = positions.len();
        self.cell = cell;
        self.planar = planar;
        let limit = DENSE_CELLS_PER_AGENT * n as i64 + 64;
        // Dense layouts, finest first: half cells with a reach-2 stencil, then cells of the
        // range; a swarm too spread out for either is hashed.
        let mut layout = None;
        let reaches: &[i64] = if DENSE_REACH > 1 {
            &[DENSE_REACH, 1]
        } else {
            &[1]
        };
        for &reach in reaches {
            self.compute_keys(positions, cell / reach as f64, planar);
            let (mut lo, mut hi) = ([i64::MAX; 3], [i64::MIN; 3]);
            for k in &self.key {
                for a in 0..3 {
                    lo[a] = lo[a].min(k[a]);
                    hi[a] = hi[a].max(k[a]);
                }
            }
            // Extents computed in i128 so that saturated keys cannot overflow.
            let dims: Vec<i128> = (0..3).map(|a| hi[a] as i128 - lo[a] as i128 + 1).collect();
            let cells = dims.iter().try_fold(1i128, |acc, d| {
                (acc * d <= limit as i128).then_some(acc * d)
            });
            if let Some(c) = cells
                && n > 0
            {
                layout = Some((
                    Layout::Dense {
                        origin: lo,
                        dims: [dims[0] as i64, dims[1] as i64, dims[2] as i64],
                        reach,
                    },
                    c as usize,
                ));
                break;
            }
        }
        let buckets = match layout {
            Some((l, c)) => {
                self.layout = l;
                c
            }
            None => {
                // The keys of the last attempt are those of cells of the range.
                let b = (2 * n).next_power_of_two().max(16);
                self.layout = Layout::Hashed { mask: b as u64 - 1 };
                b
            }
        };
        self.start.clear();
        self.start.resize(buckets + 1, 0);
        let mut own = std::mem::take(&mut self.own_bucket);
        own.clear();
        for k in &self.key {
            let b = self
                .bucket(k)
                .expect("every agent's own cell is in the grid");
            self.start[b + 1] += 1;
            own.push(b as u32);
        }
        for b in 0..buckets {
            self.start[b + 1] += self.start[b];
        }
        self.agent.clear();
        self.agent.resize(n, 0);
        self.pos.clear();
        self.pos.resize(n, [0.0; 3]);
        let keys = std::mem::take(&mut self.key);
        let mut sorted_keys = std::mem::take(&mut self.key_tmp);
        sorted_keys.clear();
        sorted_keys.resize(n, [0i64; 3]);
        // Fill using start[b] as a cursor, then restore it (start[b] = old start[b-1] end).
        for (i, ((x, k), &b)) in positions.iter().zip(&keys).zip(&own).enumerate() {
            let b = b as usize;
            let slot = self.start[b] as usize;
            self.start[b] += 1;
            self.agent[slot] = i as u32;
            self.pos[slot] = *x;
            sorted_keys[slot] = *k;
        }
        self.key = sorted_keys;
        self.key_tmp = keys;

        self.own_bucket = own;
        for b in (1..=buckets).rev() {
            self.start[b] = self.start[b - 1];
        }
        self.start[0] = 0;
    }

    /// `self.key[i] = floor(x_i / cell)` (z key 0 in planar mode).
    fn compute_keys(&mut self, positions: &[[f64; 3]], cell: f64, planar: bool) {
        let inv = 1.0 / cell;
        // Float-to-int casts saturate (and map NaN to 0), so no position can make this panic.
        let key_of = |x: &[f64; 3]| {
            [
                floor_i64(x[0] * inv),
                floor_i64(x[1] * inv),
                if planar { 0 } else { floor_i64(x[2] * inv) },
            ]
        };
        self.key.clear();
        self.key.extend(positions.iter().map(key_of));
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

    /// The slot ranges a dense grid searches for the partners of slot `si`: the forward half of
    /// the (2 reach + 1)^3 stencil as rows of 2 reach + 1 cells, each one contiguous range of
    /// slots: the rest of the own row (own cell after this slot, cells x+1..x+reach), then the
    /// rows (dy, 0) for dy = 1..reach and (dy, dz) for dz = 1..reach, dy = -reach..reach, each
    /// spanning x-reach..x+reach. Every unordered pair is thus searched exactly once.
    fn dense_rows(
        &self,
        si: usize,
        origin: [i64; 3],
        dims: [i64; 3],
        reach: i64,
        mut row: impl FnMut(std::ops::Range<usize>),
    ) {
        let bucket = |r: [i64; 3]| ((r[2] * dims[1] + r[1]) * dims[0] + r[0]) as usize;
        let zmax = if self.planar { 0 } else { reach };
        let start = &self.start;
        let k = self.key[si];
        let r = [k[0] - origin[0], k[1] - origin[1], k[2] - origin[2]];
        let x_lo = (r[0] - reach).max(0);
        let x_hi = (r[0] + reach).min(dims[0] - 1);
        row(si + 1..start[bucket([x_hi, r[1], r[2]]) + 1] as usize);
        for dz in 0..=zmax {
            let z = r[2] + dz;
            if z >= dims[2] {
                break;
            }
            let dy_lo = if dz == 0 { 1 } else { -reach };
            for dy in dy_lo..=reach {
                let y = r[1] + dy;
                if y < 0 || y >= dims[1] {
                    continue;
                }
                row(start[bucket([x_lo, y, z])] as usize..start[bucket([x_hi, y, z]) + 1] as usize);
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
                origin,
                dims,
                reach,
            } => {
                // At most 1 + reach + reach (2 reach + 1) rows per slot, reach <= DENSE_REACH.
                let mut rows = [(0usize, 0usize); MAX_ROWS];
                for si in 0..pos.len() {
                    let mut nrows = 0;
                    let mut total = 0;
                    self.dense_rows(si, origin, dims, reach, |range| {
                        rows[nrows] = (range.start, range.end);
                        nrows += 1;
                        total += range.len();
                    });
                    batch.reserve_total(batch.len + total);
                    let xi = pos[si];
                    for &(first, last) in &rows[..nrows] {
                        batch.gather(pos, first..last, &xi, cut2, planar);
                    }
                    batch.seg.push((si as u32, batch.len as u32));
                    if batch.len >= PAIR_CHUNK {
                        f(pos, &mut batch);
                        batch.len = 0;
                        batch.seg.clear();
                    }
                }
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
                origin,
                dims,
                reach,
            } => {
                for si in 0..pos.len() {
                    self.dense_rows(si, origin, dims, reach, |range| visit(si, range, None));
                }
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
                    let b = self.bucket(&ki).expect("own cell");
                    visit(si, si + 1..self.start[b + 1] as usize, Some(&ki));
                    for o in stencil {
                        let kj = [ki[0] + o[0], ki[1] + o[1], ki[2] + o[2]];
                        let b = self.bucket(&kj).expect("hashed buckets cover every key");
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
