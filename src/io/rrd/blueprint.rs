//! The viewer layout sent with every recording (Rust blueprint API of the SDK):
//! the 2D world on the left above the event log, the paper's figures on the
//! right (one tab for the controller, one for the wheels of the twin).
//!
//! The 2D view has its origin at `/` so that the static y-flip (a half turn about x) logged on
//! `world` applies: Rerun's 2D views draw y downwards, the world is y-up.

use super::sdk as rerun;
use rerun::blueprint::{
    Blueprint, ContainerLike, Grid, Horizontal, Spatial2DView, Tabs, TextLogView, TimePanel,
    TimeSeriesView, Vertical,
};

use super::writer::SIM_TIME;

/// A plot of the given entities (paths without the leading slash).
fn plot(name: &str, entities: &[String]) -> ContainerLike {
    TimeSeriesView::new(name)
        .with_origin("/")
        .with_contents(entities.iter().map(|e| format!("+ /{e}")))
        .into()
}

fn paths(prefixes: &[&str], rel: &[&str]) -> Vec<String> {
    prefixes
        .iter()
        .flat_map(|p| rel.iter().map(move |r| format!("{p}/{r}")))
        .collect()
}

/// Paper-figure plots for plants whose series live below each of `prefixes`.
fn figure_tabs(prefixes: &[&str], extra: Vec<ContainerLike>, wheels: bool) -> ContainerLike {
    let mut figures = vec![
        plot("Fig. 4: errors", &paths(prefixes, &["errors/**"])),
        plot(
            "Fig. 5: speed assignment",
            &paths(prefixes, &["speed_assignment/**"]),
        ),
        plot("Fig. 6: control v, ω", &paths(prefixes, &["control/**"])),
        plot("Fig. 7: path speed", &paths(prefixes, &["path_speed/**"])),
        plot("Lyapunov W", &paths(prefixes, &["lyapunov/**"])),
    ];
    figures.extend(extra);
    let mut tabs = vec![
        Grid::new(figures)
            .with_name("Controller")
            .with_grid_columns(2)
            .into(),
    ];
    if wheels {
        let wheel = |name: &str, signal: &str| {
            plot(
                name,
                &paths(
                    prefixes,
                    &[
                        &format!("wheels/left/{signal}"),
                        &format!("wheels/right/{signal}"),
                    ],
                ),
            )
        };
        tabs.push(
            Grid::new([
                plot(
                    "Wheel speed: command and true",
                    &paths(
                        prefixes,
                        &[
                            "wheels/left/command",
                            "wheels/right/command",
                            "wheels/left/speed",
                            "wheels/right/speed",
                        ],
                    ),
                ),
                wheel("Wheel torque", "torque"),
                wheel("Motor voltage", "voltage"),
                plot("Contact slip", &paths(prefixes, &["slip/**"])),
                plot("Normal loads", &paths(prefixes, &["loads/**"])),
            ])
            .with_name("Wheels")
            .with_grid_columns(2)
            .into(),
        );
    }
    Tabs::new(tabs).into()
}

fn finish(root: Horizontal) -> Blueprint {
    Blueprint::new(root).with_time_panel(TimePanel::new().with_timeline(SIM_TIME))
}

/// The world view over the events log, with their `shares` of the height.
fn world_and_log(title: &str, shares: [f32; 2]) -> Vertical {
    Vertical::new([
        Spatial2DView::new(title)
            .with_origin("/")
            .with_contents(["+ /world/**"])
            .into(),
        TextLogView::new("Events").with_origin("/log").into(),
    ])
    .with_row_shares(shares)
}

/// Layout of a single run; the wheel tab only for a model that has wheels.
pub(crate) fn single_run(title: &str, wheels: bool) -> Blueprint {
    let left = world_and_log(title, [0.8, 0.2]);
    finish(
        Horizontal::new([left.into(), figure_tabs(&["plots"], Vec::new(), wheels)])
            .with_column_shares([0.45, 0.55]),
    )
}

/// Layout of a live shadow: the world and the log beside the divergence,
/// the robot's commands and the twin's speed, and the twin's wheels.
pub(crate) fn shadow(title: &str) -> Blueprint {
    let left = world_and_log(title, [0.7, 0.3]);
    let plots = Vertical::new([
        plot(
            "Divergence at the horizon",
            &["plots/divergence/**".to_owned()],
        ),
        plot("Commands v, ω", &["plots/control/**".to_owned()]),
        plot("Twin speed", &["plots/path_speed/**".to_owned()]),
    ]);
    finish(Horizontal::new([left.into(), plots.into()]).with_column_shares([0.45, 0.55]))
}

/// Layout of the kinematic/twin overlay.
pub(crate) fn overlay(title: &str) -> Blueprint {
    let deviation = plot(
        "Deviation |P_kin − P_twin|",
        &["plots/deviation/**".to_owned()],
    );
    finish(
        Horizontal::new([
            Spatial2DView::new(title)
                .with_origin("/")
                .with_contents(["+ /world/**"])
                .into(),
            figure_tabs(&["plots/kinematic", "plots/twin"], vec![deviation], true),
        ])
        .with_column_shares([0.45, 0.55]),
    )
}

/// Layout of a comparison of several runs (`world/<run>/…`, `plots/<run>/…`):
/// the 2D world beside tabs of plots, one plot per signal with every run in it
/// (each run in its own colour), grouped like the single-run figures.
pub(crate) fn runs_overlay(title: &str, runs: &[&str], wheels: bool) -> Blueprint {
    world_beside(title, runs_tabs(runs, wheels))
}

/// Layout of a fleet run: the 2D world (every robot) beside a first tab
/// "Coordination" (each η_i = θ_i / ℓ_i in one plot, the coordination error
/// e(t) = max_ij |η_i − η_j| in another), then the robots' signals as in
/// [`runs_overlay`], each robot in its colour.
pub(crate) fn fleet(title: &str, robots: &[&str], wheels: bool) -> Blueprint {
    let coordination: ContainerLike = Grid::new([
        plot(
            "Normalised path parameters η_i = θ_i / ℓ_i",
            &["plots/coordination/eta/**".to_owned()],
        ),
        plot(
            "Coordination error e = max_ij |η_i − η_j|",
            &["plots/coordination/error".to_owned()],
        ),
    ])
    .with_name("Coordination")
    .with_grid_columns(1)
    .into();
    let mut tabs = vec![coordination];
    tabs.extend(runs_tabs(robots, wheels));
    world_beside(title, tabs)
}

/// The 2D world on the left, `tabs` on the right.
fn world_beside(title: &str, tabs: Vec<ContainerLike>) -> Blueprint {
    finish(
        Horizontal::new([
            Spatial2DView::new(title)
                .with_origin("/")
                .with_contents(["+ /world/**"])
                .into(),
            Tabs::new(tabs).into(),
        ])
        .with_column_shares([0.45, 0.55]),
    )
}

/// One tab per group of signals, one plot per signal with every run in it.
fn runs_tabs(runs: &[&str], wheels: bool) -> Vec<ContainerLike> {
    use super::series::{SERIES, WHEEL_SERIES};
    let every =
        |rel: &str| -> Vec<String> { runs.iter().map(|r| format!("plots/{r}/{rel}")).collect() };
    let strip_unit = |name: &str| name.split(" [").next().unwrap_or(name).to_string();
    let mut groups: Vec<(&str, Vec<ContainerLike>)> = Vec::new();
    let mut add = |group: &'static str, path: &str, name: &str| {
        let view = plot(&strip_unit(name), &every(path));
        match groups.iter_mut().find(|g| g.0 == group) {
            Some(g) => g.1.push(view),
            None => groups.push((group, vec![view])),
        }
    };
    for s in SERIES {
        let group = match s.path.split('/').next().unwrap_or("") {
            "errors" => "Errors (eq. 17)",
            "control" => "Commands v, ω",
            "path_speed" => "Path speed",
            _ => "θ, ω_s, W",
        };
        add(group, s.path, s.name);
    }
    if wheels {
        for s in WHEEL_SERIES {
            let group = if s.path.starts_with("slip") {
                "Slip"
            } else {
                "Wheels"
            };
            add(group, s.path, s.name);
        }
    }
    groups
        .into_iter()
        .map(|(name, views)| Grid::new(views).with_name(name).with_grid_columns(2).into())
        .collect()
}
