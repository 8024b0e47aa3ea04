//! Cell binning for the neighbour search (crate::mps::neighbors): a uniform grid over the candidates,
//! and the candidates of each cell stored contiguously, with their positions and what a list stores of
//! them, so that the scan of a row of cells reads memory in sequence.

use crate::base::geometry::Vec3;

/// The particles in increasing key (`by_key`) and each particle's place in that order (`rank`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct KeyOrder<'a> {
    pub(crate) by_key: &'a [u32],
    pub(crate) rank: &'a [u32],
}

/// Candidates binned in a grid: those of cell c are `sorted[cell_start[c]..cell_start[c + 1]]`, with
/// their positions in `at` and what a list stores of them in `tag`, in the same order (the scan then
/// reads memory in sequence).
#[derive(Debug, Default, Clone)]
pub(crate) struct Cells {
    pub(crate) grid: Option<Grid>,
    pub(crate) cell_start: Vec<u32>,
    pub(crate) sorted: Vec<u32>,
    pub(crate) at: Vec<Vec3>,
    pub(crate) tag: Vec<u32>,
}

impl Cells {
    /// Bins the points with `include(i)` in cells of `cell` (`cell_of` scratch). With a key order
    /// each cell holds its points in key order and a list will store `rank[i]` of a neighbour i;
    /// without one, i.
    pub(crate) fn bin(
        &mut self,
        pos: &[Vec3],
        include: impl Fn(usize) -> bool,
        cell: f64,
        dim: usize,
        cell_of: &mut Vec<u32>,
        key_order: Option<KeyOrder>,
    ) {
        let grid = Grid::covering(pos, &include, cell, dim);
        let (n, nc) = (pos.len(), grid.n_cells());
        cell_of.clear();
        cell_of.resize(n, u32::MAX);
        self.cell_start.clear();
        self.cell_start.resize(nc + 1, 0);
        for (i, p) in pos.iter().enumerate() {
            if include(i) {
                let c = grid.index(grid.coords(p)) as u32;
                cell_of[i] = c;
                self.cell_start[c as usize + 1] += 1;
            }
        }
        for c in 0..nc {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.sorted.clear();
        self.sorted.resize(self.cell_start[nc] as usize, 0);
        let mut fill: Vec<u32> = self.cell_start[..nc].to_vec();
        // In key order when there is one, so each cell's run is sorted and a list reaches its sort
        // partly ordered (the lists are the same either way).
        let mut place = |i: usize| {
            let c = cell_of[i];
            if c != u32::MAX {
                self.sorted[fill[c as usize] as usize] = i as u32;
                fill[c as usize] += 1;
            }
        };
        match key_order {
            Some(k) => k.by_key.iter().for_each(|&i| place(i as usize)),
            None => (0..n).for_each(place),
        }
        self.at.clear();
        self.at.extend(self.sorted.iter().map(|&j| pos[j as usize]));
        self.tag.clear();
        match key_order {
            Some(k) => self
                .tag
                .extend(self.sorted.iter().map(|&j| k.rank[j as usize])),
            None => self.tag.extend_from_slice(&self.sorted),
        }
        self.grid = Some(grid);
    }
}

/// A uniform grid over a bounding box.
#[derive(Debug, Clone, Copy)]
pub struct Grid {
    pub origin: Vec3,
    pub cell: f64,
    pub dims: [usize; 3],
}

impl Grid {
    /// A grid with cells of at least `cell` over the points for which `include` holds.
    pub fn covering(pos: &[Vec3], include: impl Fn(usize) -> bool, cell: f64, dim: usize) -> Grid {
        let mut lo = Vec3::repeat(f64::INFINITY);
        let mut hi = Vec3::repeat(f64::NEG_INFINITY);
        for (i, p) in pos.iter().enumerate() {
            if include(i) {
                lo = lo.inf(p);
                hi = hi.sup(p);
            }
        }
        if lo.x > hi.x {
            lo = Vec3::zeros();
            hi = Vec3::zeros();
        }
        let mut dims = [1usize; 3];
        for a in 0..dim {
            dims[a] = (((hi[a] - lo[a]) / cell).floor() as usize + 1).max(1);
        }
        Grid {
            origin: lo,
            cell,
            dims,
        }
    }

    #[inline]
    pub fn coords(&self, p: &Vec3) -> [usize; 3] {
        let mut c = [0usize; 3];
        for (a, ca) in c.iter_mut().enumerate() {
            // Truncation is the floor once negatives are clamped to 0 (and needs no libm call).
            let v = (p[a] - self.origin[a]) / self.cell;
            *ca = (v.max(0.0) as usize).min(self.dims[a] - 1);
        }
        c
    }

    /// The cell index along `axis` of the coordinate `v`, clamped to the grid.
    #[inline]
    pub fn cell_at(&self, v: f64, axis: usize) -> usize {
        let k = (v - self.origin[axis]) / self.cell;
        (k.max(0.0) as usize).min(self.dims[axis] - 1)
    }

    /// The squared distance from `p` to the slab of cells `k` along `axis` (0 inside it). The edge
    /// cells reach to infinity, since `coords` clamps points beyond the grid into them.
    #[inline]
    pub fn gap2(&self, p: &Vec3, axis: usize, k: usize) -> f64 {
        let lo = self.origin[axis] + k as f64 * self.cell;
        let hi = lo + self.cell;
        let below = if k == 0 { 0.0 } else { lo - p[axis] };
        let above = if k + 1 == self.dims[axis] {
            0.0
        } else {
            p[axis] - hi
        };
        let g = below.max(above).max(0.0);
        g * g
    }

    #[inline]
    pub fn index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    pub fn n_cells(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }
}
