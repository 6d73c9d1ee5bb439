//! The global search of the k-bend planner: a hop-limited shortest path over sampled
//! points. Points are drawn uniformly in the arena (less its margin) and kept where they
//! clear the obstacles by `c`; the path `D → p1 → … → ph → G` with `h` bends is the shortest
//! over the samples, found layer by layer (`f_h(v)`: the shortest `h`-bend path from `D` to
//! `v`) with lazy, memoised leg checks: candidates are tried cheapest first and the first
//! clear leg decides. The fewest bends that have a path win (the one-bend planner has
//! already failed when this runs); the SQP refinement then makes that path exact.
use std::collections::HashMap;

use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::arena_clearance;
use super::ctx::Ctx;

/// Rounds of the node set: each adds twice the previous count (the total stays ≤ 7×).
const NODE_ROUNDS: u32 = 3;

/// Memoised leg checks between nodes (index `usize::MAX` is the goal).
struct Legs<'c, 'a> {
    ctx: &'c mut Ctx<'a>,
    cache: HashMap<(usize, usize), bool>,
}

impl Legs<'_, '_> {
    fn clear(&mut self, nodes: &[Vector3<f64>], i: usize, j: usize) -> bool {
        let key = (i.min(j), i.max(j));
        if let Some(&v) = self.cache.get(&key) {
            return v;
        }
        let at = |k: usize| {
            if k == usize::MAX {
                self.ctx.goal
            } else {
                nodes[k]
            }
        };
        let (a, b) = (at(i), at(j));
        self.ctx.work.clearance_queries += 1;
        let v = self.ctx.field.segment_is_clear(&a, &b, self.ctx.c);
        self.cache.insert(key, v);
        v
    }
}

/// The shortest sampled path with the fewest bends (2 ≤ bends ≤ `max_bends`; one bend only
/// when the samples happen to hold one), or None when the samples hold no path.
pub(super) fn sampled_path(
    ctx: &mut Ctx<'_>,
    rng: &mut ChaCha8Rng,
    max_bends: usize,
    nodes_per_round: u32,
) -> Option<Vec<Vector3<f64>>> {
    let lo = Vector3::from(ctx.arena.min_m).add_scalar(ctx.c_arena);
    let hi = Vector3::from(ctx.arena.max_m).add_scalar(-ctx.c_arena);
    if (0..3).any(|i| lo[i] > hi[i] || !lo[i].is_finite() || !hi[i].is_finite()) {
        return None;
    }
    // Node 0 is the start D.
    let mut nodes = vec![ctx.d];
    let mut count = nodes_per_round.max(16);
    for _ in 0..NODE_ROUNDS {
        for _ in 0..count {
            ctx.work.samples += 1;
            let p = Vector3::new(
                rng.random_range(lo.x..=hi.x),
                rng.random_range(lo.y..=hi.y),
                rng.random_range(lo.z..=hi.z),
            );
            let clear = ctx.field.nearest(&p).is_none_or(|(_, d)| d >= ctx.c);
            if clear && arena_clearance(ctx.arena, &p).0 >= ctx.c_arena {
                nodes.push(p);
            }
        }
        if let Some(path) = layered(ctx, &nodes, max_bends) {
            return Some(path);
        }
        count *= 2;
    }
    None
}

/// The layered search over `nodes` (node 0 = D).
fn layered(
    ctx: &mut Ctx<'_>,
    nodes: &[Vector3<f64>],
    max_bends: usize,
) -> Option<Vec<Vector3<f64>>> {
    let n = nodes.len();
    let goal = ctx.goal;
    let mut legs = Legs {
        ctx,
        cache: HashMap::new(),
    };
    let to_goal: Vec<f64> = nodes.iter().map(|p| (goal - p).norm()).collect();
    // f[v], parent[h][v] of the current layer; layer 0 is D alone.
    let mut f = vec![f64::INFINITY; n];
    f[0] = 0.0;
    let mut parents: Vec<Vec<usize>> = Vec::new();
    for h in 1..=max_bends {
        let reach: Vec<usize> = (0..n).filter(|&u| f[u].is_finite()).collect();
        if reach.is_empty() {
            return None;
        }
        let mut next = vec![f64::INFINITY; n];
        let mut parent = vec![usize::MAX; n];
        let mut order: Vec<(f64, usize)> = Vec::with_capacity(reach.len());
        for v in 1..n {
            order.clear();
            order.extend(
                reach
                    .iter()
                    .filter(|&&u| u != v)
                    .map(|&u| (f[u] + (nodes[v] - nodes[u]).norm(), u)),
            );
            order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            for &(cost, u) in &order {
                if legs.clear(nodes, u, v) {
                    next[v] = cost;
                    parent[v] = u;
                    break;
                }
            }
        }
        parents.push(parent);
        f = next;
        // The shortest h-bend path: the cheapest node whose leg to G is clear.
        let mut ends: Vec<(f64, usize)> = (1..n)
            .filter(|&v| f[v].is_finite())
            .map(|v| (f[v] + to_goal[v], v))
            .collect();
        ends.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        if let Some(&(_, last)) = ends
            .iter()
            .find(|&&(_, v)| legs.clear(nodes, v, usize::MAX))
        {
            let mut path = vec![nodes[last]];
            let mut v = last;
            for layer in (1..h).rev() {
                v = parents[layer][v];
                path.push(nodes[v]);
            }
            path.reverse();
            debug_assert_eq!(path.len(), h);
            return Some(path);
        }
    }
    None
}
