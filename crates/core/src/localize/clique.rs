//! Maximum clique of a small undirected graph (the consensus of [`super::associate`]).
//!
//! Branch and bound with a greedy-colouring bound (Tomita & Seki's MCQ), vertices as
//! bitsets. The search is exact unless its node budget runs out, in which case it
//! returns the largest clique found so far (and says so).

/// An undirected graph on `0..n` as adjacency bitsets.
#[derive(Debug, Clone, PartialEq)]
pub struct Graph {
    n: usize,
    words: usize,
    adj: Vec<u64>,
}

/// Result of [`max_clique`].
#[derive(Debug, Clone, PartialEq)]
pub struct Clique {
    /// Vertices of the clique, ascending.
    pub vertices: Vec<usize>,
    /// False when the node budget ran out (the clique may not be maximum).
    pub exact: bool,
}

impl Graph {
    /// A graph with `n` vertices and no edges.
    pub fn new(n: usize) -> Self {
        let words = n.div_ceil(64).max(1);
        Graph {
            n,
            words,
            adj: vec![0; n * words],
        }
    }

    /// Vertex count.
    pub fn len(&self) -> usize {
        self.n
    }

    /// True without vertices.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Adds the edge `u–v` (no-op for `u == v`).
    pub fn add_edge(&mut self, u: usize, v: usize) {
        if u == v {
            return;
        }
        self.adj[u * self.words + v / 64] |= 1 << (v % 64);
        self.adj[v * self.words + u / 64] |= 1 << (u % 64);
    }

    /// Whether `u–v` is an edge.
    pub fn has_edge(&self, u: usize, v: usize) -> bool {
        self.adj[u * self.words + v / 64] >> (v % 64) & 1 == 1
    }

    fn row(&self, u: usize) -> &[u64] {
        &self.adj[u * self.words..(u + 1) * self.words]
    }

    /// Degree of `u`.
    pub fn degree(&self, u: usize) -> usize {
        self.row(u).iter().map(|w| w.count_ones() as usize).sum()
    }
}

struct Search<'a> {
    g: &'a Graph,
    best: Vec<usize>,
    current: Vec<usize>,
    steps: usize,
    budget: usize,
}

fn bits(set: &[u64]) -> impl Iterator<Item = usize> + '_ {
    set.iter().enumerate().flat_map(|(w, &word)| {
        let mut x = word;
        std::iter::from_fn(move || {
            if x == 0 {
                return None;
            }
            let b = x.trailing_zeros() as usize;
            x &= x - 1;
            Some(w * 64 + b)
        })
    })
}

fn first_bit(set: &[u64]) -> Option<usize> {
    set.iter()
        .enumerate()
        .find(|(_, &w)| w != 0)
        .map(|(i, &w)| i * 64 + w.trailing_zeros() as usize)
}

impl Search<'_> {
    /// Greedy colouring of `p`: vertices in colour order and their colour (1-based).
    fn colour(&self, p: &[u64]) -> (Vec<usize>, Vec<usize>) {
        let mut uncoloured = p.to_vec();
        let (mut order, mut colours) = (Vec::new(), Vec::new());
        let mut colour = 0;
        while uncoloured.iter().any(|&w| w != 0) {
            colour += 1;
            let mut q = uncoloured.clone();
            while let Some(v) = first_bit(&q) {
                q[v / 64] &= !(1 << (v % 64));
                uncoloured[v / 64] &= !(1 << (v % 64));
                for (qw, aw) in q.iter_mut().zip(self.g.row(v)) {
                    *qw &= !aw;
                }
                order.push(v);
                colours.push(colour);
            }
        }
        (order, colours)
    }

    fn expand(&mut self, mut p: Vec<u64>) {
        let (order, colours) = self.colour(&p);
        for i in (0..order.len()).rev() {
            if self.steps >= self.budget || self.current.len() + colours[i] <= self.best.len() {
                return;
            }
            self.steps += 1;
            let v = order[i];
            self.current.push(v);
            let next: Vec<u64> = p.iter().zip(self.g.row(v)).map(|(a, b)| a & b).collect();
            if next.iter().all(|&w| w == 0) {
                if self.current.len() > self.best.len() {
                    self.best = self.current.clone();
                }
            } else {
                self.expand(next);
            }
            self.current.pop();
            p[v / 64] &= !(1 << (v % 64));
        }
    }
}

/// The largest clique among the vertices of `candidates` (all vertices when `None`),
/// searching at most `budget` branch nodes.
pub fn max_clique(g: &Graph, candidates: Option<&[usize]>, budget: usize) -> Clique {
    let mut p = vec![0u64; g.words];
    match candidates {
        Some(c) => c.iter().for_each(|&v| p[v / 64] |= 1 << (v % 64)),
        None => (0..g.n).for_each(|v| p[v / 64] |= 1 << (v % 64)),
    }
    let mut s = Search {
        g,
        best: Vec::new(),
        current: Vec::new(),
        steps: 0,
        budget,
    };
    if bits(&p).next().is_some() {
        s.expand(p);
    }
    let exact = s.steps < s.budget;
    let mut vertices = s.best;
    vertices.sort_unstable();
    Clique { vertices, exact }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn brute_force(g: &Graph) -> usize {
        let n = g.len();
        (0u32..1 << n)
            .filter(|m| {
                (0..n).all(|u| {
                    (u + 1..n).all(|v| m >> u & 1 == 0 || m >> v & 1 == 0 || g.has_edge(u, v))
                })
            })
            .map(|m| m.count_ones() as usize)
            .max()
            .unwrap_or(0)
    }

    #[test]
    fn matches_brute_force_on_random_graphs() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        for trial in 0..60 {
            let n = 1 + trial % 14;
            let mut g = Graph::new(n);
            let density = rng.random_range(0.2..0.9);
            for u in 0..n {
                for v in u + 1..n {
                    if rng.random_bool(density) {
                        g.add_edge(u, v);
                    }
                }
            }
            let c = max_clique(&g, None, usize::MAX);
            assert!(c.exact);
            assert_eq!(c.vertices.len(), brute_force(&g), "trial {trial}");
            for (i, &u) in c.vertices.iter().enumerate() {
                for &v in &c.vertices[i + 1..] {
                    assert!(g.has_edge(u, v));
                }
            }
        }
    }

    #[test]
    fn empty_graph_and_candidate_subset() {
        assert!(max_clique(&Graph::new(0), None, 10).vertices.is_empty());
        let mut g = Graph::new(130);
        for (u, v) in [(0, 1), (1, 2), (0, 2), (100, 129), (129, 64), (64, 100)] {
            g.add_edge(u, v);
        }
        g.add_edge(2, 100);
        assert_eq!(max_clique(&g, None, 1000).vertices.len(), 3);
        let c = max_clique(&g, Some(&[64, 100, 129, 2]), 1000);
        assert_eq!(c.vertices, vec![64, 100, 129]);
    }
}
