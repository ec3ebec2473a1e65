//! What identifies the build that wrote a run folder, and
//! `provenance.json`: how the run was made (command, build, machine,
//! initial states, reference runs), typed. Fields in alphabetical order,
//! the order the file has always had.

use serde::{Deserialize, Serialize};
use serde_json::Value;

/// The git commit the program is built from (`-dirty` with uncommitted
/// changes, `unknown` outside a checkout).
pub const GIT_COMMIT: &str = env!("HARDSOFT_GIT_COMMIT");

/// `provenance.json` of a run folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    pub command_line: Vec<String>,
    /// The CPU with vendor, family, model and stepping (`machine.cpu` is
    /// its model name alone); a resumed or merged run's may differ.
    #[serde(default)]
    pub cpu: Option<String>,
    #[serde(default)]
    pub format_version: u32,
    pub git_commit: String,
    pub initial_state: InitialStates,
    pub machine: Machine,
    /// With `[md] start = "soft-thermalized"`: where MD, LAMMPS and
    /// LIGGGHTS started, since ED and they no longer share their state.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub md_start: Option<String>,
    /// The shards a `hardsoft merge` put together, in task order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub merged_from: Vec<MergedShard>,
    pub program: String,
    pub references: Vec<ReferenceEntry>,
    pub replica_seeds: Vec<u64>,
    /// The command line of a `--resume`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resumed_with: Option<Vec<String>>,
    pub scene: String,
    pub seed: u64,
    /// The SIMD path the engines ran (`portable`, `avx2`, `avx512`).
    #[serde(default)]
    pub simd: Option<String>,
    pub threads: usize,
    pub version: String,
    pub wall_s: ProvenanceWall,
}

impl Provenance {
    /// The SHA-256 of each replica's initial state, in replica order.
    pub fn initial_state_sha256(&self) -> Vec<String> {
        match &self.initial_state {
            InitialStates::One(s) => vec![s.sha256.clone()],
            InitialStates::Replicas(v) => v.iter().map(|s| s.sha256.clone()).collect(),
        }
    }
}

/// One shard of a merged run: its folder as given to `hardsoft merge`,
/// `K/M`, how it was run and where.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MergedShard {
    pub command_line: Vec<String>,
    pub cpu: Option<String>,
    pub folder: String,
    pub hostname: Option<String>,
    pub shard: String,
    pub simd: Option<String>,
    pub tasks: usize,
    pub wall_s: f64,
}

/// The initial state of a single run, or of each replica.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum InitialStates {
    Replicas(Vec<InitialState>),
    One(InitialState),
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InitialState {
    pub file: String,
    pub how: StateOrigin,
    pub sha256: String,
    pub wall_s: f64,
}

/// Where an initial state came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum StateOrigin {
    /// The shared generator (`source` is `generated`).
    Generated {
        compressed_from_volume_fraction: Option<f64>,
        lattice: String,
        source: String,
        thermalize_binary_collisions: u64,
    },
    /// A configuration of another program (`source` is its path): extended
    /// XYZ, a LAMMPS data file or a LAMMPS/LIGGGHTS dump, recognised by its
    /// content.
    Imported {
        source: String,
        /// `extxyz`, `lammps-data` or `lammps-dump`.
        format: String,
        /// The frame read (from 0) and how many the file holds.
        frame: usize,
        frames: usize,
        /// `from the file`, or how they were drawn.
        velocities: String,
        /// Always `no`: an imported state is taken as it is.
        thermalized: String,
        /// The overlap removed by an elastic ED growth run (`[init]
        /// relax_overlaps`), in σ, when there was one.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        relaxed_overlap: Option<f64>,
    },
    /// A state file (`source` is its path).
    File { source: String },
}

/// The machine a run ran on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Machine {
    pub arch: String,
    pub cores: usize,
    pub cpu: Option<String>,
    pub hostname: Option<String>,
    pub os: String,
}

impl Machine {
    /// This machine.
    pub fn this() -> Self {
        let read = |p: &str| std::fs::read_to_string(p).ok().map(|s| s.trim().to_string());
        let cpu = read("/proc/cpuinfo").and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        });
        Self {
            arch: std::env::consts::ARCH.to_string(),
            cores: std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
            cpu,
            hostname: read("/proc/sys/kernel/hostname"),
            os: std::env::consts::OS.to_string(),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProvenanceWall {
    pub initial_states: f64,
    pub total: f64,
}

/// One reference code's run of a run folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReferenceEntry {
    pub case: String,
    pub engine: String,
    pub provenance: ReferenceProvenance,
    pub replica: usize,
}

/// How a reference code's series was made: run here, or taken from a
/// recording of the same work.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ReferenceProvenance {
    Recorded(RecordedProvenance),
    Fresh(FreshProvenance),
    Imported(ImportedProvenance),
}

impl ReferenceProvenance {
    /// The code's version line.
    pub fn version(&self) -> &str {
        match self {
            ReferenceProvenance::Recorded(r) => &r.version,
            ReferenceProvenance::Fresh(f) => &f.version,
            ReferenceProvenance::Imported(i) => &i.version,
        }
    }
}

/// A run of the code here.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FreshProvenance {
    pub code: String,
    /// The command line as one shell line.
    pub command: String,
    pub command_line: Vec<String>,
    pub cwd: String,
    pub data: String,
    pub env: Vec<String>,
    pub input: String,
    pub log: String,
    /// The code's own `Loop time of …`, seconds.
    pub loop_s: Option<f64>,
    pub pair_style: Option<String>,
    /// The deck's parameters (for reading; no code reads them back).
    pub parameters: Value,
    pub version: String,
    pub wall_s: f64,
    pub warnings: Vec<String>,
}

/// A recording standing in for a run of the code.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecordedProvenance {
    pub code: String,
    pub command: String,
    pub initial_state_sha256: String,
    pub origin: String,
    pub recorded_by_hardsoft: String,
    pub recorded_with: String,
    pub recording: String,
    pub rerun: String,
    /// `recorded`.
    pub source: String,
    pub version: String,
    pub wall_s_when_recorded: f64,
}

/// A run of the code made elsewhere (by hand, on a cluster) from a deck of
/// `hardsoft export`, and brought in from its log by `hardsoft import`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImportedProvenance {
    pub code: String,
    /// The hardsoft commit that wrote the deck (from the log).
    pub deck_written_by_hardsoft: String,
    /// The command line of the import.
    pub imported_with: Vec<String>,
    pub initial_state_sha256: String,
    /// The log as given to the import (a copy is in the run folder).
    pub log: String,
    pub log_sha256: String,
    /// The code's own `Loop time of …`, seconds.
    pub loop_s: Option<f64>,
    /// MPI processes the code ran on (from the log).
    pub mpi_ranks: usize,
    /// The scene's name in the deck (absent in decks of `hardsoft run`).
    pub scene_name: Option<String>,
    /// `imported`.
    pub source: String,
    /// The code's version line.
    pub version: String,
    pub warnings: Vec<String>,
}
