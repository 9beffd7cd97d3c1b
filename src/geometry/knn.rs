//! Nearest-neighbour queries over 3D points: a static k-d tree, for the shape metrics (tens of
//! thousands of samples against tens of thousands).
//!
//! Built once in O(n log n) by median splits on the axis of largest extent, with small leaf
//! buckets; a query descends to the leaf of the query point first and prunes every subtree whose
//! splitting plane is farther than the best distance so far. Hand-written rather than a crate:
//! one query type (the single nearest point) over ~150 lines, with no dependency for the other
//! engineers' builds.

use nalgebra::Point3;

use super::GeometryError;

/// Points per leaf: small enough to prune well, large enough to keep the tree shallow.
const LEAF_SIZE: usize = 8;

enum Node {
    /// `points[start..end]` of the tree's reordered points.
    Leaf { start: usize, end: usize },
    /// A median split: points under `left` (a node index) have `coordinate[axis] ≤ value`,
    /// those under `right` have `≥ value` (ties may fall on either side).
    Split { axis: usize, value: f64, left: usize, right: usize },
}

/// A k-d tree over a fixed set of points. Query answers are indices into the slice it was
/// built from.
pub struct KdTree {
    points: Vec<Point3<f64>>,
    /// `original[i]` is the index, in the input slice, of `points[i]`.
    original: Vec<usize>,
    nodes: Vec<Node>,
}

impl KdTree {
    /// Builds the tree. Fails on a non-finite point (it has no place in a spatial order).
    pub fn new(points: &[Point3<f64>]) -> Result<Self, GeometryError> {
        if let Some(i) = points.iter().position(|p| !p.coords.iter().all(|c| c.is_finite())) {
            return Err(GeometryError::NonFinite(format!("point {i} is {}", points[i])));
        }
        let mut order: Vec<usize> = (0..points.len()).collect();
        let mut nodes = Vec::with_capacity(2 * points.len() / LEAF_SIZE + 1);
        if !points.is_empty() {
            build(points, &mut order, 0, &mut nodes);
        }
        Ok(Self { points: order.iter().map(|&i| points[i]).collect(), original: order, nodes })
    }

    /// Number of points in the tree.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The point nearest to `query`: `(index in the input slice, squared distance)`; `None` for
    /// an empty tree. Ties go to whichever the search meets first.
    pub fn nearest(&self, query: &Point3<f64>) -> Option<(usize, f64)> {
        if self.nodes.is_empty() {
            return None;
        }
        let mut best = (usize::MAX, f64::INFINITY);
        self.search(0, query, &mut best);
        Some((self.original[best.0], best.1))
    }

    fn search(&self, node: usize, query: &Point3<f64>, best: &mut (usize, f64)) {
        match self.nodes[node] {
            Node::Leaf { start, end } => {
                for i in start..end {
                    let d = (self.points[i] - query).norm_squared();
                    if d < best.1 {
                        *best = (i, d);
                    }
                }
            }
            Node::Split { axis, value, left, right } => {
                let offset = query[axis] - value;
                let (near, far) = if offset < 0.0 { (left, right) } else { (right, left) };
                self.search(near, query, best);
                if offset * offset < best.1 {
                    self.search(far, query, best);
                }
            }
        }
    }
}

/// Builds the subtree over `points[order[..]]` (where `order` is a slice of the whole index
/// array starting at `offset`), pushing nodes in pre-order; returns its node index.
fn build(points: &[Point3<f64>], order: &mut [usize], offset: usize, nodes: &mut Vec<Node>) -> usize {
    let id = nodes.len();
    if order.len() <= LEAF_SIZE {
        nodes.push(Node::Leaf { start: offset, end: offset + order.len() });
        return id;
    }
    let (mut lo, mut hi) = (points[order[0]], points[order[0]]);
    for &i in order.iter() {
        lo = lo.inf(&points[i]);
        hi = hi.sup(&points[i]);
    }
    let extent = hi - lo;
    let axis = extent.imax();
    if extent[axis] == 0.0 {
        // All points coincide: no split separates them.
        nodes.push(Node::Leaf { start: offset, end: offset + order.len() });
        return id;
    }
    let mid = order.len() / 2;
    order.select_nth_unstable_by(mid, |&a, &b| points[a][axis].total_cmp(&points[b][axis]));
    let value = points[order[mid]][axis];
    // Placeholder, patched once the children exist.
    nodes.push(Node::Leaf { start: 0, end: 0 });
    let (left_order, right_order) = order.split_at_mut(mid);
    let left = build(points, left_order, offset, nodes);
    let right = build(points, right_order, offset + mid, nodes);
    nodes[id] = Node::Split { axis, value, left, right };
    id
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn brute_force(points: &[Point3<f64>], q: &Point3<f64>) -> f64 {
        points.iter().map(|p| (p - q).norm_squared()).fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn agrees_with_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for n in [1, 2, 7, 8, 9, 100, 1000] {
            let points: Vec<Point3<f64>> = (0..n)
                .map(|_| Point3::new(rng.random::<f64>(), rng.random::<f64>() * 0.1, rng.random::<f64>() * 3.0))
                .collect();
            let tree = KdTree::new(&points).unwrap();
            assert_eq!(tree.len(), n);
            for _ in 0..200 {
                let q =
                    Point3::new(rng.random_range(-1.0..2.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..4.0));
                let (i, d) = tree.nearest(&q).unwrap();
                assert_eq!(d, (points[i] - q).norm_squared(), "index and distance agree");
                assert_eq!(d, brute_force(&points, &q), "n = {n}");
            }
        }
    }

    #[test]
    fn duplicates_empty_and_non_finite() {
        let same = vec![Point3::new(1.0, 2.0, 3.0); 50];
        let tree = KdTree::new(&same).unwrap();
        assert_eq!(tree.nearest(&Point3::origin()).map(|(_, d)| d), Some(14.0));
        let empty = KdTree::new(&[]).unwrap();
        assert!(empty.is_empty() && empty.nearest(&Point3::origin()).is_none());
        assert!(matches!(
            KdTree::new(&[Point3::origin(), Point3::new(0.0, f64::NAN, 0.0)]),
            Err(GeometryError::NonFinite(m)) if m.contains("point 1")
        ));
    }

    #[test]
    fn exact_hits_return_their_own_index() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let points: Vec<Point3<f64>> =
            (0..500).map(|_| Point3::new(rng.random(), rng.random(), rng.random())).collect();
        let tree = KdTree::new(&points).unwrap();
        for (i, p) in points.iter().enumerate() {
            assert_eq!(tree.nearest(p), Some((i, 0.0)));
        }
    }
}
