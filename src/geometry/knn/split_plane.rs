//! The k-d tree search msos used before [`super::KdTree`] pruned by bounding boxes: recursive,
//! pruning a subtree only by the distance to its splitting plane. Kept, unchanged, as the
//! reference that the tests and `benches/shape.rs` compare the faster tree against (same
//! answers, the old speed); not for new code.

use nalgebra::Point3;

use super::super::GeometryError;

/// Points per leaf, as before.
const LEAF_SIZE: usize = 8;

enum Node {
    /// `points[start..end]` of the tree's reordered points.
    Leaf { start: usize, end: usize },
    /// A median split: points under `left` (a node index) have `coordinate[axis] ≤ value`,
    /// those under `right` have `≥ value` (ties may fall on either side).
    Split { axis: usize, value: f64, left: usize, right: usize },
}

/// The previous k-d tree, split-plane pruning only. Query answers are indices into the slice
/// it was built from.
pub struct SplitPlaneKdTree {
    points: Vec<Point3<f64>>,
    /// `original[i]` is the index, in the input slice, of `points[i]`.
    original: Vec<usize>,
    nodes: Vec<Node>,
}

impl SplitPlaneKdTree {
    /// Builds the tree. Fails on a non-finite point.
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
