//! Nearest-neighbour queries over 3D points: a static k-d tree, for the shape metrics (tens of
//! thousands of samples against tens of thousands).
//!
//! Built once in O(n log n) by median splits on the axis of largest extent, with small leaf
//! buckets, nodes in pre-order, each with the tight bounding box of its points. A query walks
//! the tree with a stack (no recursion), nearer child first, and skips every node whose box is
//! farther than the best squared distance so far. The box bounds a subtree from all sides
//! (the splitting plane alone, which the previous search used, bounds it from one side only),
//! which matters most for queries away from the points — a predicted mesh that is off its
//! ground truth. [`KdTree::nearest_for_each`] answers all points of another tree, visiting them
//! in that tree's (spatially coherent) order and starting each search from the previous
//! answer, so most nodes are skipped at once; the answers are those of [`KdTree::nearest`].
//!
//! Answers are exact and do not depend on the visiting order: the nearest point by squared
//! distance, ties to the smallest input index. The box bound is exact in floating point too
//! (a point's computed squared distance is never below its box's: rounding is monotone), and a
//! box at exactly the best distance is still searched, for the ties.
//!
//! Hand-written rather than a crate: two query types (the single nearest point, and all points
//! of another tree) in ~250 lines, with no dependency for the other engineers' builds.
//! [`split_plane`] keeps the previous tree as the tests' and the benchmark's reference.

pub mod split_plane;

use nalgebra::Point3;

use super::GeometryError;

/// Points per leaf: small enough to prune well, large enough to keep the tree shallow.
const LEAF_SIZE: usize = 8;

/// Nodes on the search stack at most: the tree's depth + 1, and median splits keep the depth at
/// ⌈log₂ n⌉ ≤ 32 for the `u32` point indices.
const STACK: usize = 40;

/// A node over `points[start..end]` of the tree's reordered points, pre-order: its left child
/// (if any) is the next node.
#[derive(Debug, Clone, Copy)]
struct Node {
    /// The tight bounding box of the node's points.
    lo: [f64; 3],
    hi: [f64; 3],
    start: u32,
    end: u32,
    /// The right child's index; 0 for a leaf (the root is never anyone's child).
    right: u32,
}

impl Node {
    /// Squared distance from `q` to the box (0 inside): a lower bound of the squared distance
    /// to each of the node's points, exactly as they are computed.
    #[inline]
    fn box_distance(&self, q: &Point3<f64>) -> f64 {
        let mut d = 0.0;
        for k in 0..3 {
            let e = (self.lo[k] - q[k]).max(q[k] - self.hi[k]).max(0.0);
            d += e * e;
        }
        d
    }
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
    /// Builds the tree. Fails on a non-finite point (it has no place in a spatial order), or on
    /// more than `u32::MAX` points.
    pub fn new(points: &[Point3<f64>]) -> Result<Self, GeometryError> {
        if let Some(i) = points.iter().position(|p| !p.coords.iter().all(|c| c.is_finite())) {
            return Err(GeometryError::NonFinite(format!("point {i} is {}", points[i])));
        }
        if u32::try_from(points.len()).is_err() {
            return Err(GeometryError::InvalidConfig(format!("a k-d tree holds at most {} points, not {}", u32::MAX, points.len())));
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
    /// an empty tree. Ties go to the smallest index.
    pub fn nearest(&self, query: &Point3<f64>) -> Option<(usize, f64)> {
        if self.is_empty() {
            return None;
        }
        let (i, d) = self.search(query, 0);
        Some((self.original[i], d))
    }

    /// [`KdTree::nearest`] for every point of `queries` (another tree): element `k` is the
    /// answer for the `k`-th point of the slice `queries` was built from. `None` for an empty
    /// tree. Faster than one query at a time: the queries are visited in their tree's order and
    /// each search starts from the previous answer, usually already near.
    pub fn nearest_for_each(&self, queries: &KdTree) -> Option<Vec<(usize, f64)>> {
        if self.is_empty() {
            return None;
        }
        let mut answers = vec![(0, 0.0); queries.len()];
        let mut hint = 0;
        for (query, &k) in queries.points.iter().zip(&queries.original) {
            let (i, d) = self.search(query, hint);
            answers[k] = (self.original[i], d);
            hint = i;
        }
        Some(answers)
    }

    /// The nearest point as `(index in the tree's order, squared distance)`, the search bounded
    /// from the start by the distance to `points[start]` (any point gives the same answer; a
    /// near one skips more). The tree is not empty.
    fn search(&self, query: &Point3<f64>, start: usize) -> (usize, f64) {
        let mut best = (start, (self.points[start] - query).norm_squared());
        let mut stack = [(0u32, 0.0f64); STACK];
        stack[0] = (0, self.nodes[0].box_distance(query));
        let mut len = 1;
        while len > 0 {
            len -= 1;
            let (id, bound) = stack[len];
            // Not `>=`: a box at exactly the best distance may hold a tie with a smaller index.
            if bound > best.1 {
                continue;
            }
            let node = &self.nodes[id as usize];
            if node.right == 0 {
                for i in node.start as usize..node.end as usize {
                    let d = (self.points[i] - query).norm_squared();
                    if d < best.1 || (d == best.1 && self.original[i] < self.original[best.0]) {
                        best = (i, d);
                    }
                }
                continue;
            }
            let (left, right) = (id + 1, node.right);
            let (to_left, to_right) =
                (self.nodes[left as usize].box_distance(query), self.nodes[right as usize].box_distance(query));
            // The nearer child on top of the stack, searched first.
            let (near, to_near, far, to_far) =
                if to_left <= to_right { (left, to_left, right, to_right) } else { (right, to_right, left, to_left) };
            if to_far <= best.1 {
                stack[len] = (far, to_far);
                len += 1;
            }
            if to_near <= best.1 {
                stack[len] = (near, to_near);
                len += 1;
            }
        }
        best
    }
}

/// Builds the subtree over `points[order[..]]` (where `order` is a slice of the whole index
/// array starting at `offset`), pushing nodes in pre-order; returns its node index.
fn build(points: &[Point3<f64>], order: &mut [usize], offset: usize, nodes: &mut Vec<Node>) -> u32 {
    let id = nodes.len() as u32;
    let (mut lo, mut hi) = (points[order[0]], points[order[0]]);
    for &i in order.iter() {
        lo = lo.inf(&points[i]);
        hi = hi.sup(&points[i]);
    }
    // Indices fit: `KdTree::new` checked the point count, and there are fewer nodes than points.
    let mut node = Node { lo: lo.coords.into(), hi: hi.coords.into(), start: offset as u32, end: (offset + order.len()) as u32, right: 0 };
    let extent = hi - lo;
    let axis = extent.imax();
    // A leaf when small, or when all points coincide (no split separates them).
    if order.len() <= LEAF_SIZE || extent[axis] == 0.0 {
        nodes.push(node);
        return id;
    }
    let mid = order.len() / 2;
    order.select_nth_unstable_by(mid, |&a, &b| points[a][axis].total_cmp(&points[b][axis]));
    // Patched with the right child's index once the children exist.
    nodes.push(node);
    let (left_order, right_order) = order.split_at_mut(mid);
    build(points, left_order, offset, nodes);
    node.right = build(points, right_order, offset + mid, nodes);
    nodes[id as usize] = node;
    id
}

#[cfg(test)]
mod tests {
    use super::split_plane::SplitPlaneKdTree;
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The exact answer: smallest squared distance, ties to the smallest index.
    fn brute_force(points: &[Point3<f64>], q: &Point3<f64>) -> (usize, f64) {
        let mut best = (usize::MAX, f64::INFINITY);
        for (i, p) in points.iter().enumerate() {
            let d = (p - q).norm_squared();
            if d < best.1 {
                best = (i, d);
            }
        }
        best
    }

    fn cloud(rng: &mut ChaCha8Rng, n: usize, scale: [f64; 3], shift: f64) -> Vec<Point3<f64>> {
        (0..n)
            .map(|_| {
                Point3::new(rng.random::<f64>() * scale[0], rng.random::<f64>() * scale[1], rng.random::<f64>() * scale[2])
                    + nalgebra::Vector3::repeat(shift)
            })
            .collect()
    }

    #[test]
    fn agrees_with_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for n in [1, 2, 7, 8, 9, 17, 100, 1000] {
            let points = cloud(&mut rng, n, [1.0, 0.1, 3.0], 0.0);
            let tree = KdTree::new(&points).unwrap();
            assert_eq!(tree.len(), n);
            for _ in 0..200 {
                let q =
                    Point3::new(rng.random_range(-1.0..2.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..4.0));
                let (i, d) = tree.nearest(&q).unwrap();
                assert_eq!(d, (points[i] - q).norm_squared(), "index and distance agree");
                assert_eq!((i, d), brute_force(&points, &q), "n = {n}");
            }
        }
    }

    #[test]
    fn nearest_for_each_agrees_with_brute_force_and_the_split_plane_tree() {
        // Queries inside the cloud, around it, and far off it (a misplaced prediction).
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for (n, m, shift) in [(1, 5, 0.0), (9, 40, 0.5), (1000, 1500, 0.0), (2000, 700, 0.3), (1500, 1500, 5.0)] {
            let points = cloud(&mut rng, n, [0.2, 0.1, 0.15], 0.0);
            let queries = cloud(&mut rng, m, [0.3, 0.1, 0.2], shift);
            let tree = KdTree::new(&points).unwrap();
            let answers = tree.nearest_for_each(&KdTree::new(&queries).unwrap()).unwrap();
            let old = SplitPlaneKdTree::new(&points).unwrap();
            assert_eq!(answers.len(), m);
            for (q, &answer) in queries.iter().zip(&answers) {
                assert_eq!(answer, brute_force(&points, q), "n = {n}, m = {m}");
                assert_eq!(answer, tree.nearest(q).unwrap());
                assert_eq!(answer, old.nearest(q).unwrap(), "the previous search, no ties here");
            }
        }
        let empty = KdTree::new(&[]).unwrap();
        assert!(empty.nearest_for_each(&KdTree::new(&[Point3::origin()]).unwrap()).is_none());
        assert_eq!(KdTree::new(&[Point3::origin()]).unwrap().nearest_for_each(&empty), Some(vec![]));
    }

    #[test]
    fn ties_go_to_the_smallest_index_in_any_order() {
        // A lattice with many duplicates: every query has many points at the same distance.
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let points: Vec<Point3<f64>> = (0..3000)
            .map(|_| Point3::new(f64::from(rng.random_range(0..6)), f64::from(rng.random_range(0..5)), f64::from(rng.random_range(0..4))))
            .collect();
        let queries: Vec<Point3<f64>> = (0..500)
            .map(|_| Point3::new(f64::from(rng.random_range(-2..16)) * 0.5, f64::from(rng.random_range(-2..12)) * 0.5, 0.5))
            .collect();
        let tree = KdTree::new(&points).unwrap();
        let answers = tree.nearest_for_each(&KdTree::new(&queries).unwrap()).unwrap();
        for (q, answer) in queries.iter().zip(answers) {
            assert_eq!(answer, brute_force(&points, q));
            assert_eq!(tree.nearest(q), Some(answer));
        }
    }

    #[test]
    fn duplicates_empty_and_non_finite() {
        let same = vec![Point3::new(1.0, 2.0, 3.0); 50];
        let tree = KdTree::new(&same).unwrap();
        assert_eq!(tree.nearest(&Point3::origin()), Some((0, 14.0)));
        let empty = KdTree::new(&[]).unwrap();
        assert!(empty.is_empty() && empty.nearest(&Point3::origin()).is_none());
        assert!(matches!(
            KdTree::new(&[Point3::origin(), Point3::new(0.0, f64::NAN, 0.0)]),
            Err(GeometryError::NonFinite(m)) if m.contains("point 1")
        ));
        // Squared distances that overflow are still answers (the point, not a sentinel).
        let huge = [Point3::new(1e200, 0.0, 0.0), Point3::new(-1e200, 0.0, 0.0)];
        assert_eq!(KdTree::new(&huge).unwrap().nearest(&Point3::new(0.0, 1e200, 0.0)), Some((0, f64::INFINITY)));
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
        let answers = tree.nearest_for_each(&tree).unwrap();
        assert!(answers.iter().enumerate().all(|(i, &a)| a == (i, 0.0)));
    }
}
