//! Static walls and obstacles of a scenario, in the world frame.

use serde::Deserialize;

use crate::error::{Checker, ConfigError};

/// One static obstacle. Tables in a scenario: `[[arena.obstacles]]` with `shape = "…"`.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum Obstacle {
    /// A rectangle of `size = [length, width]` [m] centred at `center`, rotated by `angle` [rad].
    Rectangle {
        center: [f64; 2],
        size: [f64; 2],
        #[serde(default)]
        angle: f64,
    },
    /// A disc.
    Circle { center: [f64; 2], radius: f64 },
    /// A convex polygon, vertices counter-clockwise [m].
    Polygon { points: Vec<[f64; 2]> },
}

/// The arena: a list of static obstacles (walls are thin rectangles).
#[derive(Debug, Clone, PartialEq, Default, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Arena {
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
}

impl Arena {
    pub fn validate(&self, c: &Checker<'_>) -> Result<(), ConfigError> {
        for (i, o) in self.obstacles.iter().enumerate() {
            let key = |f: &str| format!("arena.obstacles[{i}].{f}");
            match o {
                Obstacle::Rectangle {
                    center,
                    size,
                    angle,
                } => {
                    c.finite(&key("center"), center[0])?;
                    c.finite(&key("center"), center[1])?;
                    c.positive(&key("size"), size[0])?;
                    c.positive(&key("size"), size[1])?;
                    c.finite(&key("angle"), *angle)?;
                }
                Obstacle::Circle { center, radius } => {
                    c.finite(&key("center"), center[0])?;
                    c.finite(&key("center"), center[1])?;
                    c.positive(&key("radius"), *radius)?;
                }
                Obstacle::Polygon { points } => {
                    if points.len() < 3 {
                        return Err(c.err(&key("points"), "a polygon needs at least 3 points"));
                    }
                    for p in points {
                        c.finite(&key("points"), p[0])?;
                        c.finite(&key("points"), p[1])?;
                    }
                    if !is_convex_ccw(points) {
                        return Err(c.err(
                            &key("points"),
                            "must be a convex polygon with counter-clockwise vertices",
                        ));
                    }
                }
            }
        }
        Ok(())
    }
}

impl Obstacle {
    /// The outline as a closed polygon (circles sampled at `n` points), for display.
    pub fn outline(&self, n: usize) -> Vec<[f64; 2]> {
        match self {
            Obstacle::Rectangle {
                center,
                size,
                angle,
            } => {
                let (s, co) = angle.sin_cos();
                let (hx, hy) = (size[0] / 2.0, size[1] / 2.0);
                [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
                    .iter()
                    .map(|&(x, y)| [center[0] + co * x - s * y, center[1] + s * x + co * y])
                    .collect()
            }
            Obstacle::Circle { center, radius } => (0..n)
                .map(|k| {
                    let a = std::f64::consts::TAU * k as f64 / n as f64;
                    [center[0] + radius * a.cos(), center[1] + radius * a.sin()]
                })
                .collect(),
            Obstacle::Polygon { points } => points.clone(),
        }
    }
}

fn is_convex_ccw(p: &[[f64; 2]]) -> bool {
    let n = p.len();
    (0..n).all(|i| {
        let (a, b, c) = (p[i], p[(i + 1) % n], p[(i + 2) % n]);
        (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]) > 0.0
    })
}
