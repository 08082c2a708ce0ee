//! Static walls and obstacles of a scenario, in the world frame.

use serde::Deserialize;

use crate::error::{Checker, ConfigError};

/// One static obstacle. Tables in a scenario: `[[arena.obstacles]]` with `shape = "…"`.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum Obstacle {
    /// A rectangle of `size = [length, width]` \[m\] centred at `center`, rotated by `angle` \[rad\].
    Rectangle {
        center: [f64; 2],
        size: [f64; 2],
        #[serde(default)]
        angle: f64,
    },
    /// A disc.
    Circle { center: [f64; 2], radius: f64 },
    /// A convex polygon, vertices counter-clockwise \[m\].
    Polygon { points: Vec<[f64; 2]> },
}

/// An obstacle's table as a scenario writes it: read field by field (rather
/// than as an internally tagged enum, which buffers the table and loses the
/// position of a bad value), then checked against its shape.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleTable {
    shape: Shape,
    center: Option<[f64; 2]>,
    size: Option<[f64; 2]>,
    angle: Option<f64>,
    radius: Option<f64>,
    points: Option<Vec<[f64; 2]>>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
enum Shape {
    Rectangle,
    Circle,
    Polygon,
}

impl TryFrom<ObstacleTable> for Obstacle {
    type Error = String;

    fn try_from(t: ObstacleTable) -> Result<Self, String> {
        let need = |v: Option<[f64; 2]>, k: &str, shape: &str| {
            v.ok_or_else(|| format!("a {shape} needs `{k}`"))
        };
        let extra = |present: &[(&str, bool)], shape: &str| match present.iter().find(|p| p.1) {
            Some((k, _)) => Err(format!("a {shape} has no `{k}`")),
            None => Ok(()),
        };
        match t.shape {
            Shape::Rectangle => {
                extra(
                    &[
                        ("radius", t.radius.is_some()),
                        ("points", t.points.is_some()),
                    ],
                    "rectangle",
                )?;
                Ok(Obstacle::Rectangle {
                    center: need(t.center, "center", "rectangle")?,
                    size: need(t.size, "size", "rectangle")?,
                    angle: t.angle.unwrap_or(0.0),
                })
            }
            Shape::Circle => {
                extra(
                    &[
                        ("size", t.size.is_some()),
                        ("angle", t.angle.is_some()),
                        ("points", t.points.is_some()),
                    ],
                    "circle",
                )?;
                Ok(Obstacle::Circle {
                    center: need(t.center, "center", "circle")?,
                    radius: t.radius.ok_or("a circle needs `radius`")?,
                })
            }
            Shape::Polygon => {
                extra(
                    &[
                        ("center", t.center.is_some()),
                        ("size", t.size.is_some()),
                        ("angle", t.angle.is_some()),
                        ("radius", t.radius.is_some()),
                    ],
                    "polygon",
                )?;
                Ok(Obstacle::Polygon {
                    points: t.points.ok_or("a polygon needs `points`")?,
                })
            }
        }
    }
}

/// The `[arena]` table as written.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArenaTable {
    #[serde(default)]
    obstacles: Vec<ObstacleTable>,
}

impl ArenaTable {
    /// The arena, each obstacle checked against its shape and validated;
    /// errors name the obstacle, `arena.obstacles[i]`.
    pub fn build(self, c: &Checker<'_>) -> Result<Arena, ConfigError> {
        let obstacles = self
            .obstacles
            .into_iter()
            .enumerate()
            .map(|(i, t)| {
                Obstacle::try_from(t).map_err(|r| c.err(&format!("arena.obstacles[{i}]"), r))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let arena = Arena { obstacles };
        arena.validate(c)?;
        Ok(arena)
    }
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
