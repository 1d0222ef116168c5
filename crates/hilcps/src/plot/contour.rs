//! Marching squares: level sets of a function sampled on a regular grid.
//!
//! A grid point is *inside* when its value is `>= level` (NaN is outside). Each cell
//! whose four corners are not all on one side is crossed by one segment, or two for a
//! saddle (diagonal corners inside), disambiguated by the mean of the four corners (the
//! cell centre): when it is inside, the two inside corners are joined through the
//! centre. Crossing points are linearly interpolated along the grid edges. Segments
//! are then chained into polylines through the edges they share, so each connected
//! piece of the level set comes out as one polyline, closed (first point repeated
//! last) unless it leaves the grid.

use reach_predict::analysis::DensityGrid;
use std::collections::HashMap;

/// The level set `{f = level}` of `grid` as polylines; a closed one repeats its first
/// point at the end.
pub fn contour_lines(grid: &DensityGrid, level: f64) -> Vec<Vec<[f64; 2]>> {
    let mc = March::new(grid, level);
    let segs = mc.segments();
    chain(&mc, &segs)
}

/// The level set as unordered segments (two per saddle cell, one per other crossed
/// cell).
pub fn contour_segments(grid: &DensityGrid, level: f64) -> Vec<[[f64; 2]; 2]> {
    let mc = March::new(grid, level);
    mc.segments().into_iter().map(|(a, b)| [mc.point(a), mc.point(b)]).collect()
}

struct March<'a> {
    g: &'a DensityGrid,
    level: f64,
    nx: usize,
    ny: usize,
}

impl<'a> March<'a> {
    fn new(g: &'a DensityGrid, level: f64) -> Self {
        March { g, level, nx: g.nx, ny: g.ny }
    }

    fn inside(&self, i: usize, j: usize) -> bool {
        self.g.at(i, j) >= self.level
    }

    /// Id of the horizontal edge from `(i, j)` to `(i + 1, j)`.
    fn h(&self, i: usize, j: usize) -> usize {
        j * (self.nx - 1) + i
    }

    /// Id of the vertical edge from `(i, j)` to `(i, j + 1)`.
    fn v(&self, i: usize, j: usize) -> usize {
        (self.nx - 1) * self.ny + j * self.nx + i
    }

    /// The crossing point on an edge.
    fn point(&self, edge: usize) -> [f64; 2] {
        let hcount = (self.nx - 1) * self.ny;
        let ((i0, j0), (i1, j1)) = if edge < hcount {
            let (j, i) = (edge / (self.nx - 1), edge % (self.nx - 1));
            ((i, j), (i + 1, j))
        } else {
            let e = edge - hcount;
            let (j, i) = (e / self.nx, e % self.nx);
            ((i, j), (i, j + 1))
        };
        let (a, b) = (self.g.at(i0, j0), self.g.at(i1, j1));
        let t =
            if a.is_finite() && b.is_finite() && a != b { ((self.level - a) / (b - a)).clamp(0.0, 1.0) } else { 0.5 };
        let (x0, y0, x1, y1) = (self.g.centre_x(i0), self.g.centre_y(j0), self.g.centre_x(i1), self.g.centre_y(j1));
        [x0 + t * (x1 - x0), y0 + t * (y1 - y0)]
    }

    /// Segments as pairs of edge ids.
    fn segments(&self) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        if self.nx < 2 || self.ny < 2 {
            return out;
        }
        for j in 0..self.ny - 1 {
            for i in 0..self.nx - 1 {
                // Corners counter-clockwise from the lower left, and the edges between them.
                let c = [self.inside(i, j), self.inside(i + 1, j), self.inside(i + 1, j + 1), self.inside(i, j + 1)];
                let e = [self.h(i, j), self.v(i + 1, j), self.h(i, j + 1), self.v(i, j)];
                let crossed: Vec<usize> = (0..4).filter(|&k| c[k] != c[(k + 1) % 4]).map(|k| e[k]).collect();
                match crossed.len() {
                    2 => out.push((crossed[0], crossed[1])),
                    4 => {
                        let vals = [self.g.at(i, j), self.g.at(i + 1, j), self.g.at(i + 1, j + 1), self.g.at(i, j + 1)];
                        let centre_inside = vals.iter().sum::<f64>() / 4.0 >= self.level;
                        // Cut off each corner of the kind that is isolated: the outside
                        // corners when the centre is inside, else the inside ones. Corner
                        // k lies between edges k - 1 and k.
                        for k in 0..4 {
                            if c[k] != centre_inside {
                                out.push((e[(k + 3) % 4], e[k]));
                            }
                        }
                    }
                    _ => {}
                }
            }
        }
        out
    }
}

/// Chains segments (pairs of edge ids) into polylines of points.
fn chain(mc: &March<'_>, segs: &[(usize, usize)]) -> Vec<Vec<[f64; 2]>> {
    // Each edge is shared by at most two cells, so by at most two segments.
    let mut at: HashMap<usize, Vec<usize>> = HashMap::with_capacity(2 * segs.len());
    for (s, &(a, b)) in segs.iter().enumerate() {
        at.entry(a).or_default().push(s);
        at.entry(b).or_default().push(s);
    }
    let mut used = vec![false; segs.len()];
    let mut lines = Vec::new();
    let other = |s: usize, e: usize| if segs[s].0 == e { segs[s].1 } else { segs[s].0 };
    for start in 0..segs.len() {
        if used[start] {
            continue;
        }
        used[start] = true;
        let (first, second) = segs[start];
        // Walk forward from `second`.
        let walk = |from: usize, used: &mut Vec<bool>| {
            let mut path = Vec::new();
            let mut cur = from;
            while let Some(&s) = at.get(&cur).and_then(|v| v.iter().find(|&&s| !used[s])) {
                used[s] = true;
                cur = other(s, cur);
                path.push(cur);
            }
            path
        };
        let fwd = walk(second, &mut used);
        let closed = fwd.last() == Some(&first);
        let mut edges = Vec::with_capacity(fwd.len() + 2);
        if !closed {
            // Extend backwards from `first`, then reverse that part onto the front.
            let mut back = walk(first, &mut used);
            back.reverse();
            edges.extend(back);
        }
        edges.push(first);
        edges.push(second);
        edges.extend(fwd);
        lines.push(edges.into_iter().map(|e| mc.point(e)).collect());
    }
    lines
}
