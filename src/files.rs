//! Output file settings (`File` and `FileType` in MercuryDPM): which files are written, how
//! often, and the counters a restart continues from. Plain data; the writers live in `io`.

use std::fmt;
use std::str::FromStr;

/// How a file is written.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FileType {
    /// Not written.
    NoFile,
    /// All saves appended to `<name>.<ext>` (the restart file is overwritten).
    OneFile,
    /// One file per save: `<name>.<ext>.0`, `.1`, ...
    MultipleFiles,
    /// As `MultipleFiles` with zero-padded numbers: `.0000`, `.0001`, ...
    MultipleFilesPadded,
}

impl FileType {
    pub const ALL: [FileType; 4] =
        [FileType::NoFile, FileType::OneFile, FileType::MultipleFiles, FileType::MultipleFilesPadded];

    pub fn as_str(self) -> &'static str {
        match self {
            FileType::NoFile => "NO_FILE",
            FileType::OneFile => "ONE_FILE",
            FileType::MultipleFiles => "MULTIPLE_FILES",
            FileType::MultipleFilesPadded => "MULTIPLE_FILES_PADDED",
        }
    }

    /// MercuryDPM's numeric code (`-fileType k`).
    pub fn from_code(k: i64) -> Option<FileType> {
        FileType::ALL.get(usize::try_from(k).ok()?).copied()
    }

    pub fn is_on(self) -> bool {
        self != FileType::NoFile
    }
}

impl fmt::Display for FileType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for FileType {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        FileType::ALL.into_iter().find(|t| t.as_str() == s).ok_or_else(|| {
            format!("unknown file type '{s}' (expected NO_FILE, ONE_FILE, MULTIPLE_FILES or MULTIPLE_FILES_PADDED)")
        })
    }
}

/// One output file: type, save interval and counters.
#[derive(Clone, Debug, PartialEq)]
pub struct FileSettings {
    pub file_type: FileType,
    /// Steps between saves.
    pub save_count: u64,
    /// Number of saves so far.
    pub counter: u64,
    /// Step of the last save (None before the first).
    pub last_saved_step: Option<u64>,
    /// File name if it differs from `<name>.<ext>`.
    pub name: Option<String>,
}

impl FileSettings {
    pub fn new(file_type: FileType, save_count: u64) -> Self {
        FileSettings { file_type, save_count, counter: 0, last_saved_step: None, name: None }
    }

    /// Due at step n if nothing was saved yet or n ≥ last + saveCount (`File::saveCurrentTimeStep`).
    pub fn is_due(&self, step: u64) -> bool {
        self.file_type.is_on()
            && match self.last_saved_step {
                None => true,
                Some(last) => step >= last.saturating_add(self.save_count.max(1)),
            }
    }

    /// Record a save at `step`.
    pub fn mark_saved(&mut self, step: u64) {
        self.counter += 1;
        self.last_saved_step = Some(step);
    }

    /// Record a save outside the schedule (the end of a run): it is counted (it has a file
    /// number), but the next save stays where the schedule puts it, so a run continued from
    /// this state saves at the same steps as one that never stopped.
    pub fn mark_extra_save(&mut self) {
        self.counter += 1;
    }
}

/// Lengths in bytes of the files a run appends to (ONE_FILE `.data`, `.fstat`, `.ene` and the
/// `.pvd` collections) after its last write, as a restart file records them: a run continued
/// from that restart file cuts each file back to this length first, so what a killed run wrote
/// after its last restart file is neither duplicated nor left in between. `None`: not known
/// (nothing written yet, MULTIPLE_FILES, or a file from MercuryDPM).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AppendedLengths {
    pub data: Option<u64>,
    pub fstat: Option<u64>,
    pub ene: Option<u64>,
    pub particles_pvd: Option<u64>,
    pub walls_pvd: Option<u64>,
}

/// All output files of a simulation, as MercuryDPM's `DPMBase` holds them.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputSettings {
    pub data: FileSettings,
    pub fstat: FileSettings,
    pub ene: FileSettings,
    pub restart: FileSettings,
    pub stat: FileSettings,
    pub interaction: FileSettings,
    /// Particle VTU series, written with the data file's schedule.
    pub particles_vtk: bool,
    /// Wall VTU: ONE_FILE = once, MULTIPLE_FILES = at every save.
    pub walls_vtk: FileType,
    /// VTU counters (particles, walls), as in MercuryDPM's `writeVTK` restart record.
    pub vtk_particle_counter: u64,
    pub vtk_wall_counter: u64,
    pub vtk_last_saved_step: Option<u64>,
    /// Arguments passed to xballs by the `.xballs` script.
    pub xballs_arguments: String,
    /// Lengths of the appended files after the last write.
    pub lengths: AppendedLengths,
}

impl Default for OutputSettings {
    /// MercuryDPM's defaults: data, fstat, ene and restart ONE_FILE, saveCount 1000.
    fn default() -> Self {
        let one = FileSettings::new(FileType::OneFile, 1000);
        OutputSettings {
            data: one.clone(),
            fstat: one.clone(),
            ene: one.clone(),
            restart: one.clone(),
            stat: one,
            interaction: FileSettings::new(FileType::NoFile, 1000),
            particles_vtk: false,
            walls_vtk: FileType::NoFile,
            vtk_particle_counter: 0,
            vtk_wall_counter: 0,
            vtk_last_saved_step: None,
            xballs_arguments: String::new(),
            lengths: AppendedLengths::default(),
        }
    }
}

impl OutputSettings {
    /// Whether an output file writes the particles' orientations: the `.data` file (Euler
    /// angles) or the restart file.
    pub fn writes_orientations(&self) -> bool {
        self.data.file_type != FileType::NoFile || self.restart.file_type != FileType::NoFile
    }

    /// `setSaveCount(n)`: every file saves every n steps.
    pub fn set_save_count(&mut self, n: u64) {
        for f in self.all_mut() {
            f.save_count = n;
        }
    }

    /// `setFileType(t)`: every file gets type t.
    pub fn set_file_type(&mut self, t: FileType) {
        for f in [&mut self.data, &mut self.fstat, &mut self.ene, &mut self.restart, &mut self.stat] {
            f.file_type = t;
        }
    }

    pub fn all_mut(&mut self) -> [&mut FileSettings; 6] {
        [&mut self.data, &mut self.fstat, &mut self.ene, &mut self.restart, &mut self.stat, &mut self.interaction]
    }

    /// Whether the VTU series is due at step n (data file's schedule, even if no .data is written).
    pub fn vtk_due(&self, step: u64) -> bool {
        (self.particles_vtk || self.walls_vtk.is_on())
            && match self.vtk_last_saved_step {
                None => true,
                Some(last) => step >= last.saturating_add(self.data.save_count.max(1)),
            }
    }

    /// Whether anything at all is due at step n.
    pub fn any_due(&self, step: u64) -> bool {
        self.data.is_due(step)
            || self.fstat.is_due(step)
            || self.ene.is_due(step)
            || self.restart.is_due(step)
            || self.vtk_due(step)
    }
}
