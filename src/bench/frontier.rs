//! The Pareto frontier of cost against error, and how far a point lies off it.
//!
//! A point is on the frontier when no other point is at most as costly and
//! at most as wrong with one of the two strictly less. Exact ties are all
//! kept. Points whose cost or error is not finite are never on it.

/// One point: cost (ms) and error (the sweep's metric), with its row index.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    /// Cost: the row's median GPU time, ms.
    pub cost: f64,
    /// Error: the sweep's error metric (`NaN` when the row has none, which keeps it off the
    /// frontier).
    pub error: f64,
    /// Index of the point's row in the caller's list.
    pub index: usize,
}

/// Indices (into `points`) of the frontier, by increasing cost.
pub fn frontier(points: &[Point]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len())
        .filter(|&i| points[i].cost.is_finite() && points[i].error.is_finite())
        .collect();
    order.sort_by(|&a, &b| {
        points[a]
            .cost
            .total_cmp(&points[b].cost)
            .then(points[a].error.total_cmp(&points[b].error))
    });
    let mut out: Vec<usize> = Vec::new();
    let mut best = f64::INFINITY;
    let mut last: Option<(f64, f64)> = None;
    for i in order {
        let p = points[i];
        if p.error < best {
            best = p.error;
            out.push(i);
            last = Some((p.cost, p.error));
        } else if last == Some((p.cost, p.error)) {
            out.push(i);
        }
    }
    out
}

/// How far `p` lies off a frontier (given as points).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Distance {
    /// `p.cost` over the cheapest frontier cost reaching `p.error` or
    /// better (1 on the frontier).
    pub cost_ratio: f64,
    /// `p.error` minus the best frontier error at `p.cost` or cheaper (0 on
    /// the frontier; `None` when nothing on it is that cheap).
    pub error_excess: Option<f64>,
}

/// How far `p` lies off `frontier`: `cost_ratio` is 1 when no frontier point is as accurate as `p`
/// (or the cheapest has zero cost); `error_excess` is clamped at 0.
pub fn distance(p: &Point, frontier: &[Point]) -> Distance {
    let cheapest = frontier
        .iter()
        .filter(|f| f.error <= p.error)
        .map(|f| f.cost)
        .fold(f64::INFINITY, f64::min);
    let best = frontier
        .iter()
        .filter(|f| f.cost <= p.cost)
        .map(|f| f.error)
        .fold(f64::INFINITY, f64::min);
    Distance {
        cost_ratio: if cheapest.is_finite() && cheapest > 0.0 {
            p.cost / cheapest
        } else {
            1.0
        },
        error_excess: best.is_finite().then(|| (p.error - best).max(0.0)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pts(v: &[(f64, f64)]) -> Vec<Point> {
        v.iter()
            .enumerate()
            .map(|(index, &(cost, error))| Point { cost, error, index })
            .collect()
    }

    #[test]
    fn dominated_points_are_off_and_ties_stay() {
        let p = pts(&[
            (1.0, 0.5),
            (2.0, 0.2),
            (1.5, 0.6),
            (3.0, 0.2),
            (2.0, 0.2),
            (0.5, f64::NAN),
        ]);
        let f = frontier(&p);
        assert_eq!(f, vec![0, 1, 4]);
        let fp: Vec<Point> = f.iter().map(|&i| p[i]).collect();
        let d = distance(&p[3], &fp);
        assert_eq!(d.cost_ratio, 1.5);
        assert_eq!(d.error_excess, Some(0.0));
        let d = distance(&p[2], &fp);
        assert!((d.error_excess.unwrap() - 0.1).abs() < 1e-12);
    }
}
