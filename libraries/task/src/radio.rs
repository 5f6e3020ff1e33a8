//! The radio graph over all entities: agents `0..N`, then T1 (`N`) and T2 (`N + 1`).
//!
//! An edge joins two entities iff their distance is at most the radio range ([`in_range`], the one
//! definition every module uses). The graph is a fixed array of 64-bit adjacency masks: it is
//! rebuilt every decision step (and may be every integration step), so building it and asking for
//! components never allocates, and a flood fill over masks costs a few word operations per entity.

use nalgebra::Vector2;

/// Largest number of entities a graph holds (one bit each in a `u64`).
pub const MAX_ENTITIES: usize = 64;

/// Whether two positions are in radio range: distance ≤ `range` (compared squared, so that every
/// caller draws the boundary identically).
pub fn in_range(a: Vector2<f64>, b: Vector2<f64>, range: f64) -> bool {
    (a - b).norm_squared() <= range * range
}

/// Index of T1 among the entities of a task with `agents` agents.
pub fn t1(agents: usize) -> usize {
    agents
}

/// Index of T2 among the entities of a task with `agents` agents.
pub fn t2(agents: usize) -> usize {
    agents + 1
}

/// An undirected graph over at most [`MAX_ENTITIES`] entities.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RadioGraph {
    len: usize,
    adjacency: [u64; MAX_ENTITIES],
}

impl RadioGraph {
    /// The radio graph of entities at `positions` (normalized) with radio range `range`.
    ///
    /// # Panics
    /// If there are more than [`MAX_ENTITIES`] positions (a validated task never has).
    pub fn new(positions: &[Vector2<f64>], range: f64) -> Self {
        let mut graph = Self::empty(positions.len());
        for (i, &a) in positions.iter().enumerate() {
            for (j, &b) in positions.iter().enumerate().skip(i + 1) {
                if in_range(a, b, range) {
                    graph.add_edge(i, j);
                }
            }
        }
        graph
    }

    /// A graph of `len` entities and no edges.
    ///
    /// # Panics
    /// If `len` exceeds [`MAX_ENTITIES`].
    pub fn empty(len: usize) -> Self {
        assert!(
            len <= MAX_ENTITIES,
            "{len} entities exceed the radio graph's {MAX_ENTITIES}"
        );
        Self {
            len,
            adjacency: [0; MAX_ENTITIES],
        }
    }

    /// Joins `a` and `b` (no self-loops: `a == b` is ignored).
    pub fn add_edge(&mut self, a: usize, b: usize) {
        if a != b {
            self.adjacency[a] |= 1 << b;
            self.adjacency[b] |= 1 << a;
        }
    }

    /// Number of entities.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the graph has no entities.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether `a` and `b` are joined by an edge.
    pub fn adjacent(&self, a: usize, b: usize) -> bool {
        self.adjacency[a] & (1 << b) != 0
    }

    /// The entities joined to `a`, ascending.
    pub fn neighbours(&self, a: usize) -> impl Iterator<Item = usize> + use<> {
        bits(self.adjacency[a])
    }

    /// The set of entities connected to `start` (itself included), as a bit mask.
    pub fn component_mask(&self, start: usize) -> u64 {
        let mut component = 1u64 << start;
        let mut frontier = component;
        while frontier != 0 {
            let i = frontier.trailing_zeros() as usize;
            frontier &= frontier - 1;
            let new = self.adjacency[i] & !component;
            component |= new;
            frontier |= new;
        }
        component
    }

    /// Whether a path joins `a` and `b`.
    pub fn connected(&self, a: usize, b: usize) -> bool {
        self.component_mask(a) & (1 << b) != 0
    }

    /// A path from `a` to `b` with the fewest hops (`[a, …, b]`; `[a]` when `a == b`; ties broken
    /// the same way every time), or `None` when they are not connected.
    pub fn shortest_path(&self, a: usize, b: usize) -> Option<Vec<usize>> {
        let mut parent = [usize::MAX; MAX_ENTITIES];
        let mut seen = 1u64 << a;
        let mut frontier = seen;
        while frontier != 0 && seen & (1 << b) == 0 {
            let mut next = 0;
            for i in bits(frontier) {
                let new = self.adjacency[i] & !seen & !next;
                for j in bits(new) {
                    parent[j] = i;
                }
                next |= new;
            }
            seen |= next;
            frontier = next;
        }
        if seen & (1 << b) == 0 {
            return None;
        }
        let mut path = vec![b];
        while let Some(&last) = path.last().filter(|&&i| i != a) {
            path.push(parent[last]);
        }
        path.reverse();
        Some(path)
    }

    /// Whether a T1–T2 path exists, in a graph over `agents` agents and the two targets.
    pub fn bridged(&self, agents: usize) -> bool {
        self.connected(t1(agents), t2(agents))
    }

    /// Size of the largest connected component (0 for an empty graph).
    pub fn largest_component(&self) -> usize {
        self.components()
            .map(|c| c.count_ones() as usize)
            .max()
            .unwrap_or(0)
    }

    /// The connected components as bit masks, in order of their lowest entity.
    pub fn components(&self) -> impl Iterator<Item = u64> + '_ {
        let mut remaining = self.all();
        std::iter::from_fn(move || {
            if remaining == 0 {
                return None;
            }
            let component = self.component_mask(remaining.trailing_zeros() as usize);
            remaining &= !component;
            Some(component)
        })
    }

    fn all(&self) -> u64 {
        if self.len == MAX_ENTITIES {
            u64::MAX
        } else {
            (1u64 << self.len) - 1
        }
    }
}

/// The indices of the set bits of a mask, ascending.
pub fn bits(mut mask: u64) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        if mask == 0 {
            return None;
        }
        let i = mask.trailing_zeros() as usize;
        mask &= mask - 1;
        Some(i)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::collections::VecDeque;

    /// Components by breadth-first search over adjacency lists, as a label per entity.
    fn bfs_labels(positions: &[Vector2<f64>], range: f64) -> Vec<usize> {
        let n = positions.len();
        let adjacency: Vec<Vec<usize>> = (0..n)
            .map(|i| {
                (0..n)
                    .filter(|&j| j != i && in_range(positions[i], positions[j], range))
                    .collect()
            })
            .collect();
        let mut label = vec![usize::MAX; n];
        for start in 0..n {
            if label[start] != usize::MAX {
                continue;
            }
            label[start] = start;
            let mut queue = VecDeque::from([start]);
            while let Some(i) = queue.pop_front() {
                for &j in &adjacency[i] {
                    if label[j] == usize::MAX {
                        label[j] = start;
                        queue.push_back(j);
                    }
                }
            }
        }
        label
    }

    /// Hops from `start` to every entity by breadth-first search (`usize::MAX`: unreachable).
    fn bfs_hops(positions: &[Vector2<f64>], range: f64, start: usize) -> Vec<usize> {
        let mut hops = vec![usize::MAX; positions.len()];
        hops[start] = 0;
        let mut queue = VecDeque::from([start]);
        while let Some(i) = queue.pop_front() {
            for j in 0..positions.len() {
                if j != i && hops[j] == usize::MAX && in_range(positions[i], positions[j], range) {
                    hops[j] = hops[i] + 1;
                    queue.push_back(j);
                }
            }
        }
        hops
    }

    fn positions(max: usize) -> impl Strategy<Value = Vec<Vector2<f64>>> {
        prop::collection::vec((0.0..1.0f64, 0.0..1.0f64), 2..=max)
            .prop_map(|v| v.into_iter().map(|(x, y)| Vector2::new(x, y)).collect())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        #[test]
        fn matches_brute_force_bfs(positions in positions(MAX_ENTITIES), range in 0.0..0.4f64) {
            let graph = RadioGraph::new(&positions, range);
            let labels = bfs_labels(&positions, range);
            let n = positions.len();
            for a in 0..n {
                for b in 0..n {
                    prop_assert_eq!(graph.connected(a, b), labels[a] == labels[b]);
                    if a != b {
                        prop_assert_eq!(
                            graph.adjacent(a, b),
                            in_range(positions[a], positions[b], range)
                        );
                    }
                }
            }
            let largest = (0..n).map(|l| labels.iter().filter(|&&x| x == l).count()).max();
            prop_assert_eq!(Some(graph.largest_component()), largest);
            let mut distinct = labels.clone();
            distinct.sort_unstable();
            distinct.dedup();
            prop_assert_eq!(graph.components().count(), distinct.len());
            prop_assert_eq!(graph.bridged(n - 2), labels[n - 2] == labels[n - 1]);
        }

        #[test]
        fn shortest_paths_are_paths_of_the_fewest_hops(
            positions in positions(MAX_ENTITIES),
            range in 0.0..0.4f64,
        ) {
            let graph = RadioGraph::new(&positions, range);
            let (a, b) = (positions.len() - 2, positions.len() - 1);
            let hops = bfs_hops(&positions, range, a);
            match graph.shortest_path(a, b) {
                None => prop_assert_eq!(hops[b], usize::MAX),
                Some(path) => {
                    prop_assert_eq!((path[0], path[path.len() - 1]), (a, b));
                    prop_assert_eq!(path.len() - 1, hops[b]);
                    for hop in path.windows(2) {
                        prop_assert!(graph.adjacent(hop[0], hop[1]), "{:?}", path);
                    }
                }
            }
        }
    }

    #[test]
    fn the_shortest_path_skips_a_detour() {
        // 0 – 1 – 2 – 3 and a shortcut 0 – 4 – 3.
        let mut graph = RadioGraph::empty(5);
        for (a, b) in [(0, 1), (1, 2), (2, 3), (0, 4), (4, 3)] {
            graph.add_edge(a, b);
        }
        assert_eq!(graph.shortest_path(0, 3), Some(vec![0, 4, 3]));
        assert_eq!(graph.shortest_path(2, 2), Some(vec![2]));
        let mut cut = RadioGraph::empty(5);
        cut.add_edge(0, 1);
        assert_eq!(cut.shortest_path(0, 3), None);
    }

    #[test]
    fn a_chain_at_exactly_the_range_bridges() {
        // T1 at 0, agents every 0.25 (exactly representable), T2 at 1: edges at distance = range.
        let p: Vec<Vector2<f64>> = [0.25, 0.5, 0.75, 0.0, 1.0]
            .iter()
            .map(|&x| Vector2::new(x, 0.0))
            .collect();
        let graph = RadioGraph::new(&p, 0.25);
        assert!(graph.bridged(3));
        assert_eq!(graph.largest_component(), 5);
        assert_eq!(graph.neighbours(0).collect::<Vec<_>>(), vec![1, 3]);
        let broken = RadioGraph::new(&p, 0.2499);
        assert!(!broken.bridged(3));
        assert_eq!(broken.largest_component(), 1);
    }

    #[test]
    fn full_graph_of_max_entities() {
        let p = vec![Vector2::new(0.5, 0.5); MAX_ENTITIES];
        let graph = RadioGraph::new(&p, 0.0);
        assert_eq!(graph.largest_component(), MAX_ENTITIES);
        assert_eq!(graph.components().count(), 1);
        assert_eq!(RadioGraph::empty(0).largest_component(), 0);
    }
}
