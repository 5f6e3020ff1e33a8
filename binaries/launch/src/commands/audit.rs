//! `swarmbridge audit RECORDING`: a recording (`swarmbridge run --record`, docs/recording.md)
//! audited again, episode by episode, with its own model and task and the same audit the world
//! runs; optionally each episode drawn as SVG.
//!
//! With frames after every integration step (`--record-every integration`) the audit is the
//! world's own, to the bit; with frames at decision steps only it samples their ends. It also
//! says how the team stood against its targets (coverage by the targets' separation, the team's
//! extent along them: `swarmbridge_sim::formation`).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::Serialize;
use swarmbridge_sim::formation::{Formation, FormationSummary};
use swarmbridge_sim::recording::{EpisodeAudit, Frame, RecordEvery, RecordingReader, reaudit};
use swarmbridge_viz::{StripBuilder, View, Wanted, svg};

/// Arguments of `swarmbridge audit`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A recording (JSON lines) written by `swarmbridge run --record` or `sb-world --record`.
    recording: PathBuf,
    /// Write the audit of every episode as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Draw each episode as `arena<A>-episode<E>.svg` in this directory: its last decision step
    /// to scale, with every UAV's and target's track since the episode began.
    #[arg(long, value_name = "DIR")]
    plot: Option<PathBuf>,
}

/// What `--json` writes.
#[derive(Debug, Serialize)]
struct AuditReport<'a> {
    recording: &'a Path,
    every: RecordEvery,
    experiment: &'a str,
    safety_violations: usize,
    formation: &'a FormationSummary,
    episodes: &'a [EpisodeAudit],
}

/// Opens a JSON-lines recording and reads its header.
pub(crate) fn open(path: &Path) -> Result<RecordingReader<BufReader<File>>> {
    let file = File::open(path).with_context(|| format!("opening {}", path.display()))?;
    RecordingReader::new(BufReader::new(file))
        .with_context(|| format!("reading {}", path.display()))
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let recording = open(&args.recording)?;
    let header = recording.header.clone();
    // One pass: the formation looks at every frame the audit reads.
    let mut formation = Formation::new(&header.experiment.task);
    let frames = recording.inspect(|frame| {
        if let Ok(frame) = frame {
            formation.observe(frame);
        }
    });
    let episodes = reaudit(&header, frames)
        .with_context(|| format!("auditing {}", args.recording.display()))?;
    let formation = formation.summary();
    println!(
        "{}: experiment {}, {} agents, frames every {} step",
        args.recording.display(),
        header.experiment.name,
        header.experiment.task.agents,
        header.every
    );
    for e in &episodes {
        let a = &e.audit;
        println!(
            "arena {:>2} episode {:>3}: frames {:>6}  coverage {:5.1}%  violations {} (sets {}, \
             collisions {}, outside E_c {})  min distance {:.3} m",
            e.arena,
            e.episode,
            e.frames,
            e.coverage_pct,
            a.violations(),
            a.set_conflicts,
            a.collisions,
            a.outside_outer,
            a.min_distance_m
        );
    }
    let violations = episodes.iter().map(|e| e.audit.violations()).sum();
    let min_distance = episodes
        .iter()
        .map(|e| e.audit.min_distance_m)
        .fold(f64::INFINITY, f64::min);
    println!(
        "episodes {}  frames {}  safety violations {violations}  min distance {min_distance:.3} m",
        episodes.len(),
        episodes.iter().map(|e| e.frames).sum::<usize>()
    );
    print_formation(&formation);
    if header.every == RecordEvery::Decision {
        println!(
            "(frames at decision steps only: the audit samples their ends; record with \
             --record-every integration for the world's full audit)"
        );
    }
    if let Some(path) = &args.json {
        let report = AuditReport {
            recording: &args.recording,
            every: header.every,
            experiment: &header.experiment.name,
            safety_violations: violations,
            formation: &formation,
            episodes: &episodes,
        };
        std::fs::write(path, serde_json::to_string_pretty(&report)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(dir) = &args.plot {
        plot(&args.recording, dir)?;
    }
    Ok(())
}

fn print_formation(f: &FormationSummary) {
    let bins: Vec<String> = f
        .by_separation
        .iter()
        .filter_map(|b| {
            let pct = b.coverage_pct()?;
            let range = match b.to_r {
                Some(to) => format!("{:.1}–{to:.1} r", b.from_r),
                None => format!("≥ {:.1} r", b.from_r),
            };
            Some(format!("{range}: {pct:.1} % of {}", b.decision_steps))
        })
        .collect();
    println!(
        "coverage by the targets' separation (r: radio range; decision steps): {}",
        bins.join(", ")
    );
    println!(
        "team's extent along T1–T2 {:.2} r, its centroid {:.2} r from the targets' midpoint (means \
         over {} decision steps)",
        f.mean_extent_r, f.mean_centroid_offset_r, f.decision_steps
    );
}

/// One SVG per episode: its last decision step drawn to scale, with every track since the
/// episode began (the drawing of `swarmbridge frames`).
fn plot(recording: &Path, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let reader = open(recording)?;
    let view = View::new(&reader.header).context("designing the recording's UAV model")?;
    let mut strips: BTreeMap<(u16, u32), StripBuilder> = BTreeMap::new();
    for frame in reader {
        let frame: Frame = frame.with_context(|| format!("reading {}", recording.display()))?;
        strips
            .entry((frame.arena, frame.episode))
            .or_insert_with(|| StripBuilder::new(Wanted::Last))
            .push(&view, &frame);
    }
    let episodes = strips.len();
    for ((arena, episode), strip) in strips {
        let panels = strip
            .finish(&view)
            .with_context(|| format!("arena {arena} episode {episode}"))?;
        let path = dir.join(format!("arena{arena}-episode{episode}.svg"));
        std::fs::write(
            &path,
            svg::strip(&view, &svg::title(&view, &panels), &panels),
        )
        .with_context(|| format!("writing {}", path.display()))?;
    }
    eprintln!("{episodes} episode plots in {}", dir.display());
    Ok(())
}
