//! The output writer: at the start of every step it writes what is due (`DPMBase::writeOutputFiles`),
//! and once more at the end of a run (`finaliseSolve`). Counters live in the simulation's
//! [`OutputSettings`](crate::files::OutputSettings), so a restart continues them.
//!
//! Crash safety:
//! * every record of a ONE_FILE stream (`.data`, `.fstat`, `.ene`, `.pvd`) goes to the file in
//!   one `write` call when it is saved, so a killed run leaves complete records, except that the
//!   kernel may stop a write between memory pages when the process is killed: the record being
//!   written then (an `.fstat` record of a few thousand contacts spans many pages) can be cut;
//! * restart files (and the `.xballs`/`.py` scripts) are written to `<file>.tmp` and renamed over
//!   the file ([`write_atomic`]), so a restart file is never half-written: a failed write leaves
//!   the previous one as it was;
//! * small scenes format and write their saves on a worker thread, from a copy of the state
//!   taken when the save is due, in order: the restart file of a save is written after its other
//!   records, so the lengths it records are on disk; the end of a run, a failure and an
//!   interrupt wait for the worker (a killed process loses at most the saves still queued);
//! * the restart file records how long each appended file was when it was written
//!   ([`AppendedLengths`](crate::files::AppendedLengths)); a writer [resuming](OutputWriter::resume)
//!   from it cuts the files back to those lengths before appending, so a run killed after its
//!   last restart file and continued from it has no record twice and none missing.
//!
//! The save schedule is MercuryDPM's, with one difference: the forced write at the end of a run
//! (and a restart file written on an interrupt) is an extra save that does not move the
//! schedule, so a run continued from its restart file saves at the same steps as one that never
//! stopped, and its appended files are byte for byte those of the uninterrupted run.

use super::{data, ene, fstat, restart, vtk};
use crate::error::{Error, Result};
use crate::files::{FileSettings, FileType};
use crate::simulation::Simulation;
use std::collections::BTreeSet;
use std::fs::{File, OpenOptions};
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// Writes a simulation's output files into one directory.
///
/// What a save writes is decided and counted on the stepping thread ([`OutputWriter::write_due`]);
/// for scenes up to [`BACKGROUND_MAX_PARTICLES`] particles the formatting and writing happen on a
/// worker thread, from a copy of the state, in save order (at most [`QUEUED_SAVES`] saves behind),
/// while the run goes on. The files, the lengths the restart files record and the lists of files
/// written are complete once the writer is synced: [`OutputWriter::sync`], [`OutputWriter::write_final`],
/// [`OutputWriter::write_restart_now`], and the end of [`crate::run::run`] do it.
pub struct OutputWriter {
    dir: PathBuf,
    enabled: bool,
    /// Scenes up to this many particles are written by the worker.
    background_max: usize,
    scripts_written: bool,
    /// The open files and what was written: here, or on the worker's thread while it runs.
    files: Option<Files>,
    worker: Option<Worker>,
}

/// Scenes up to this many particles format and write their outputs on a worker thread, from a
/// copy of the state (the copy costs far less than the formatting; above this the copy's memory
/// counts, and the files are written in the step).
pub const BACKGROUND_MAX_PARTICLES: usize = 65_536;

/// Saves the worker may be behind before a new one waits for it.
pub const QUEUED_SAVES: usize = 2;

impl Drop for OutputWriter {
    /// Outputs still being written are finished (their error was the run's to report).
    fn drop(&mut self) {
        let _ = self.join_worker();
    }
}

/// Which stream of the writer a file belongs to.
#[derive(Clone, Copy)]
enum Stream {
    Data = 0,
    Ene = 1,
    Fstat = 2,
}

/// An open ONE_FILE stream and its length.
struct OneFile {
    file: File,
    len: u64,
}

/// The open files of a writer and what it wrote.
struct Files {
    dir: PathBuf,
    append: bool,
    /// Open ONE_FILE streams, indexed by [`Stream`].
    streams: [Option<OneFile>; 3],
    pvd_particles: Option<Pvd>,
    pvd_walls: Option<Pvd>,
    written: BTreeSet<PathBuf>,
    last_restart: Option<PathBuf>,
    notes: Vec<String>,
}

/// What one save writes, decided (and counted in the state's output settings) when it is due.
#[derive(Default)]
struct Save {
    /// The `.xballs` and `.py` scripts (the first save).
    scripts: bool,
    data: Option<PathBuf>,
    fstat: Option<PathBuf>,
    ene: Option<PathBuf>,
    /// `<name>Particle_<k>.vtu` and `<name>Wall_<k>.vtu`.
    particles_vtu: Option<u64>,
    walls_vtu: Option<u64>,
    restart: Option<PathBuf>,
}

/// The thread that writes the saves of a small scene, from copies of its state.
struct Worker {
    jobs: std::sync::mpsc::SyncSender<(Save, Box<Simulation>)>,
    /// Set when a save failed: the worker stops, the next save or sync reports the error.
    failed: std::sync::Arc<std::sync::atomic::AtomicBool>,
    handle: std::thread::JoinHandle<(Files, Option<crate::files::AppendedLengths>, Result<()>)>,
}

impl OutputWriter {
    /// Write into `dir` (created if missing); files of a previous run are replaced.
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        let dir = dir.into();
        let files = Files {
            dir: dir.clone(),
            append: false,
            streams: [None, None, None],
            pvd_particles: None,
            pvd_walls: None,
            written: BTreeSet::new(),
            last_restart: None,
            notes: Vec::new(),
        };
        OutputWriter {
            dir,
            enabled: true,
            background_max: BACKGROUND_MAX_PARTICLES,
            scripts_written: false,
            files: Some(files),
            worker: None,
        }
    }

    /// Write the saves of scenes up to `particles` particles on the worker thread (default
    /// [`BACKGROUND_MAX_PARTICLES`]; 0: always in the step). The files are the same either way.
    pub fn background_up_to(mut self, particles: usize) -> Self {
        self.background_max = particles;
        self
    }

    /// Append to existing files instead of replacing them (continuing a restarted run); each
    /// file is first cut back to the length the simulation's restart state records for it.
    pub fn appending(mut self, append: bool) -> Self {
        self.files_mut().append = append;
        self
    }

    /// A writer that writes nothing (benchmarks).
    pub fn disabled() -> Self {
        let mut w = OutputWriter::new(".");
        w.enabled = false;
        w
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Files written so far, sorted (complete once synced).
    pub fn files_written(&self) -> Vec<PathBuf> {
        self.files.as_ref().map(|f| f.written.iter().cloned().collect()).unwrap_or_default()
    }

    /// The restart file this writer wrote last (the last good state on disk; known once synced).
    pub fn last_restart(&self) -> Option<&Path> {
        self.files.as_ref().and_then(|f| f.last_restart.as_deref())
    }

    /// What the writer did that a user should know (files cut back on resuming), since the last
    /// call (complete once synced).
    pub fn take_notes(&mut self) -> Vec<String> {
        self.files.as_mut().map(|f| std::mem::take(&mut f.notes)).unwrap_or_default()
    }

    /// Open now the files an appending writer continues (instead of at their first save), so
    /// they are cut back at once and [`OutputWriter::take_notes`] can tell before the run.
    pub fn resume(&mut self, sim: &mut Simulation) -> Result<()> {
        if !self.enabled {
            return Ok(());
        }
        self.sync(sim)?;
        self.files_mut().resume(sim)
    }

    /// Whether saves go to the worker thread (from the first one until the next sync).
    pub fn writes_in_background(&self) -> bool {
        self.worker.is_some()
    }

    /// Whether some file will be written at `step`.
    pub fn is_due(&self, sim: &Simulation, step: u64) -> bool {
        self.enabled && sim.output.any_due(step)
    }

    /// Write every file that is due at the current step.
    pub fn write_due(&mut self, sim: &mut Simulation) -> Result<()> {
        if self.is_due(sim, sim.steps) {
            self.write(sim, false)?;
        }
        Ok(())
    }

    /// Write every file that is switched on, due or not (end of a run); everything is complete
    /// on disk when this returns.
    pub fn write_final(&mut self, sim: &mut Simulation) -> Result<()> {
        if self.enabled {
            self.write(sim, true)?;
        }
        self.sync(sim)
    }

    /// Wait for the saves being written on the worker thread, report their error, and bring the
    /// lengths of the appended files into `sim` (its next restart file records them).
    pub fn sync(&mut self, sim: &mut Simulation) -> Result<()> {
        let (lengths, result) = self.join_worker();
        if let Some(l) = lengths {
            sim.output.lengths = l;
        }
        result
    }

    /// Write a restart file of the current state now, outside the save schedule (an interrupted
    /// run), to the restart file's base name (`<name>.restart`) whatever its file type; the
    /// counters and the schedule stay as they are, so a run continued from it writes what the
    /// uninterrupted run would have written. Returns its path.
    pub fn write_restart_now(&mut self, sim: &mut Simulation) -> Result<PathBuf> {
        self.sync(sim)?;
        sim.sync_velocities();
        let name = sim.output.restart.name.clone().unwrap_or_else(|| format!("{}.restart", sim.name));
        let path = self.dir.join(name);
        let mut gathered = None;
        if sim.is_decomposed() {
            sim.with_domain(|d, s| gathered = d.gather(s));
            if gathered.is_none() {
                // another rank writes it
                return Ok(path);
            }
        }
        let whole = gathered.as_ref().unwrap_or(sim);
        std::fs::create_dir_all(&self.dir).map_err(|e| Error::io(&self.dir, e))?;
        self.files_mut().write_restart(whole, &path)?;
        Ok(path)
    }

    fn files_mut(&mut self) -> &mut Files {
        self.files.as_mut().expect("the writer's files are here unless a worker runs, and callers sync first")
    }

    /// Decide and count what is due, then write it here or hand it to the worker.
    fn write(&mut self, sim: &mut Simulation, force: bool) -> Result<()> {
        sim.sync_velocities();
        if sim.is_decomposed() {
            // rank 0 writes the gathered scene; the others keep the same counters
            let mut whole = None;
            sim.with_domain(|d, s| whole = d.gather(s));
            return match whole {
                Some(mut w) => {
                    let written = self.write_serial(&mut w, force);
                    sim.output = w.output;
                    written
                }
                None => {
                    self.plan(sim, force);
                    Ok(())
                }
            };
        }
        self.write_serial(sim, force)
    }

    /// [`OutputWriter::write`] of a scene held whole.
    fn write_serial(&mut self, sim: &mut Simulation, force: bool) -> Result<()> {
        std::fs::create_dir_all(&self.dir).map_err(|e| Error::io(&self.dir, e))?;
        let save = self.plan(sim, force);
        if sim.particles.len() > self.background_max {
            self.sync(sim)?;
            return self.files_mut().write(&save, sim);
        }
        if self.worker.as_ref().is_some_and(|w| w.failed.load(std::sync::atomic::Ordering::Acquire)) {
            // the worker stopped at an error: report it
            self.sync(sim)?;
        }
        let worker = match &mut self.worker {
            Some(w) => w,
            None => {
                let files = self.files.take().expect("no worker runs, so the files are here");
                self.worker.insert(Worker::start(files))
            }
        };
        if worker.jobs.send((save, Box::new(sim.clone()))).is_err() {
            // the worker ended early: at an error, which the sync reports
            self.sync(sim)?;
        }
        Ok(())
    }

    /// What is due now (everything switched on with `force`), counted in the state's settings:
    /// a forced save off the schedule is counted but leaves the schedule alone.
    fn plan(&mut self, sim: &mut Simulation, force: bool) -> Save {
        let step = sim.steps;
        let mut save = Save { scripts: !self.scripts_written, ..Save::default() };
        self.scripts_written = true;
        let due = |f: &FileSettings| f.file_type.is_on() && (force || f.is_due(step));
        let mark = |f: &mut FileSettings| if f.is_due(step) { f.mark_saved(step) } else { f.mark_extra_save() };
        let name = sim.name.clone();
        let out = &mut sim.output;
        if due(&out.data) {
            mark(&mut out.data);
            save.data = Some(numbered(&self.dir, &name, &out.data, "data"));
        }
        if due(&out.fstat) {
            mark(&mut out.fstat);
            save.fstat = Some(numbered(&self.dir, &name, &out.fstat, "fstat"));
        }
        if due(&out.ene) {
            mark(&mut out.ene);
            save.ene = Some(numbered(&self.dir, &name, &out.ene, "ene"));
        }
        let vtk_scheduled = out.vtk_due(step);
        if vtk_scheduled || (force && (out.particles_vtk || out.walls_vtk.is_on())) {
            if vtk_scheduled {
                out.vtk_last_saved_step = Some(step);
            }
            if out.particles_vtk {
                save.particles_vtu = Some(out.vtk_particle_counter);
                out.vtk_particle_counter += 1;
            }
            let once_done = out.walls_vtk == FileType::OneFile && out.vtk_wall_counter > 0;
            if out.walls_vtk.is_on() && !once_done && !sim.walls.is_empty() {
                save.walls_vtu = Some(out.vtk_wall_counter);
                out.vtk_wall_counter += 1;
            }
        }
        if due(&out.restart) {
            mark(&mut out.restart);
            save.restart = Some(numbered(&self.dir, &name, &out.restart, "restart"));
        }
        save
    }

    /// Wait for the worker (if one runs) and take the files back: the appended files' lengths
    /// after its last save, and its error.
    fn join_worker(&mut self) -> (Option<crate::files::AppendedLengths>, Result<()>) {
        let Some(Worker { jobs, handle, .. }) = self.worker.take() else { return (None, Ok(())) };
        drop(jobs);
        match handle.join() {
            Ok((files, lengths, result)) => {
                self.files = Some(files);
                (lengths, result)
            }
            Err(_) => {
                let e = Error::io(&self.dir, std::io::Error::other("the thread writing the outputs failed"));
                (None, Err(e))
            }
        }
    }
}

impl Worker {
    /// A thread that writes the saves it is sent, in order, until the sender is dropped or a
    /// save fails. The appended files' lengths are carried from save to save (each copy of the
    /// state was taken before the previous saves were written).
    fn start(mut files: Files) -> Worker {
        let (jobs, rx) = std::sync::mpsc::sync_channel::<(Save, Box<Simulation>)>(QUEUED_SAVES);
        let failed = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let flag = failed.clone();
        let handle = std::thread::spawn(move || {
            let mut lengths = None;
            for (save, mut sim) in rx {
                if let Some(l) = lengths {
                    sim.output.lengths = l;
                }
                let result = files.write(&save, &mut sim);
                lengths = Some(sim.output.lengths);
                if result.is_err() {
                    flag.store(true, std::sync::atomic::Ordering::Release);
                    return (files, lengths, result);
                }
            }
            (files, lengths, Ok(()))
        });
        Worker { jobs, failed, handle }
    }
}

impl Files {
    fn resume(&mut self, sim: &mut Simulation) -> Result<()> {
        std::fs::create_dir_all(&self.dir).map_err(|e| Error::io(&self.dir, e))?;
        for which in [Stream::Data, Stream::Ene, Stream::Fstat] {
            if settings(sim, which).file_type == FileType::OneFile {
                self.stream(sim, which)?;
            }
        }
        let out = &sim.output;
        if out.particles_vtk {
            let path = self.dir.join(format!("{}.pvd", sim.name));
            Pvd::open(&mut self.pvd_particles, &path, self.append, out.lengths.particles_pvd, &mut self.notes)?;
        }
        if out.walls_vtk.is_on() && !sim.walls.is_empty() {
            let path = self.dir.join(format!("{}Wall.pvd", sim.name));
            Pvd::open(&mut self.pvd_walls, &path, self.append, out.lengths.walls_pvd, &mut self.notes)?;
        }
        Ok(())
    }

    /// Format and write one save of `sim` (its output settings counted for this save already),
    /// recording the appended files' new lengths in `sim`.
    fn write(&mut self, save: &Save, sim: &mut Simulation) -> Result<()> {
        if save.scripts {
            self.write_scripts(sim)?;
        }
        if let Some(path) = &save.data {
            self.emit(sim, Stream::Data, path, &data::block(sim))?;
        }
        if let Some(path) = &save.fstat {
            self.emit(sim, Stream::Fstat, path, &fstat::block(sim))?;
        }
        if let Some(path) = &save.ene {
            self.emit(sim, Stream::Ene, path, &ene::line(sim))?;
        }
        if let Some(k) = save.particles_vtu {
            self.vtu(sim, false, k)?;
        }
        if let Some(k) = save.walls_vtu {
            self.vtu(sim, true, k)?;
        }
        if let Some(path) = &save.restart {
            self.write_restart(sim, path)?;
        }
        Ok(())
    }

    /// The `k`th VTU file of the particles (or the walls) and its entry in their `.pvd`
    /// collection, whose new length `sim` records.
    fn vtu(&mut self, sim: &mut Simulation, walls: bool, k: u64) -> Result<()> {
        let kind = if walls { "Wall" } else { "Particle" };
        let file = format!("{}{kind}_{k}.vtu", sim.name);
        let path = self.dir.join(&file);
        if walls {
            vtk::write_walls(sim, &path)?
        } else {
            vtk::write_particles(sim, &path)?
        }
        self.written.insert(path);
        let pvd = self.dir.join(format!("{}{}.pvd", sim.name, if walls { "Wall" } else { "" }));
        let lengths = &mut sim.output.lengths;
        let (slot, recorded) = if walls {
            (&mut self.pvd_walls, &mut lengths.walls_pvd)
        } else {
            (&mut self.pvd_particles, &mut lengths.particles_pvd)
        };
        let len = Pvd::open(slot, &pvd, self.append, *recorded, &mut self.notes)?.add(&pvd, sim.time, &file)?;
        *recorded = Some(len);
        self.written.insert(pvd);
        Ok(())
    }

    /// Write a restart file (atomically): then it is the last good one.
    fn write_restart(&mut self, sim: &Simulation, path: &Path) -> Result<()> {
        write_atomic(path, &restart::to_string(sim))?;
        self.written.insert(path.to_path_buf());
        self.last_restart = Some(path.to_path_buf());
        Ok(())
    }

    fn write_scripts(&mut self, sim: &Simulation) -> Result<()> {
        if sim.output.data.file_type.is_on() {
            let path = self.dir.join(format!("{}.xballs", sim.name));
            let args = &sim.output.xballs_arguments;
            let text = format!(
                "#!/bin/bash\n# view {name}.data with xballs (MercuryDPM's viewer)\nxballs -format {} -f {name}.data -s 1 {args} $*\n",
                data::format_number(sim),
                name = sim.name
            );
            write_atomic(&path, &text)?;
            self.written.insert(path.clone());
            set_executable(&path);
        }
        if sim.output.particles_vtk || sim.output.walls_vtk.is_on() {
            let path = self.dir.join(format!("{}.py", sim.name));
            write_atomic(&path, &vtk::paraview_script(sim))?;
            self.written.insert(path);
        }
        Ok(())
    }

    /// The open ONE_FILE stream `which`, opened (and, appending, cut back to the recorded
    /// length) on first use.
    fn stream(&mut self, sim: &Simulation, which: Stream) -> Result<&mut OneFile> {
        let slot = which as usize;
        if self.streams[slot].is_none() {
            let path = numbered(&self.dir, &sim.name, settings(sim, which), ext(which));
            let recorded = match which {
                Stream::Data => sim.output.lengths.data,
                Stream::Ene => sim.output.lengths.ene,
                Stream::Fstat => sim.output.lengths.fstat,
            };
            let f = if self.append { open_continued(&path, recorded, &mut self.notes)? } else { open_new(&path)? };
            self.streams[slot] = Some(f);
        }
        Ok(self.streams[slot].as_mut().expect("opened above"))
    }

    fn emit(&mut self, sim: &mut Simulation, which: Stream, path: &Path, text: &str) -> Result<()> {
        // every .ene file starts with its header: each of MULTIPLE_FILES, a new ONE_FILE
        let header = matches!(which, Stream::Ene).then(ene::header);
        if settings(sim, which).file_type == FileType::OneFile {
            let s = self.stream(sim, which)?;
            let record = match header {
                Some(h) if s.len == 0 => h + text,
                _ => text.to_string(),
            };
            // one write per record: a killed run leaves whole records (but the one being written)
            s.file.write_all(record.as_bytes()).map_err(|e| Error::io(path, e))?;
            s.len += record.len() as u64;
            let len = Some(s.len);
            let lengths = &mut sim.output.lengths;
            match which {
                Stream::Data => lengths.data = len,
                Stream::Ene => lengths.ene = len,
                Stream::Fstat => lengths.fstat = len,
            }
        } else {
            let record = header.unwrap_or_default() + text;
            std::fs::write(path, record).map_err(|e| Error::io(path, e))?;
        }
        self.written.insert(path.to_path_buf());
        Ok(())
    }
}

/// `<dir>/<name>.<ext>`, or `<name>.<ext>.<k>` for MULTIPLE_FILES (k = saves before this one).
fn numbered(dir: &Path, sim_name: &str, f: &FileSettings, ext: &str) -> PathBuf {
    let base = f.name.clone().unwrap_or_else(|| format!("{sim_name}.{ext}"));
    let k = f.counter.saturating_sub(1);
    let name = match f.file_type {
        FileType::MultipleFiles => format!("{base}.{k}"),
        FileType::MultipleFilesPadded => format!("{base}.{k:04}"),
        _ => base,
    };
    dir.join(name)
}

/// The settings of a stream's file.
fn settings(sim: &Simulation, which: Stream) -> &FileSettings {
    match which {
        Stream::Data => &sim.output.data,
        Stream::Ene => &sim.output.ene,
        Stream::Fstat => &sim.output.fstat,
    }
}

fn ext(which: Stream) -> &'static str {
    match which {
        Stream::Data => "data",
        Stream::Ene => "ene",
        Stream::Fstat => "fstat",
    }
}

fn open_new(path: &Path) -> Result<OneFile> {
    let file = File::create(path).map_err(|e| Error::io(path, e))?;
    Ok(OneFile { file, len: 0 })
}

/// Open a file to continue it: cut back to `recorded` bytes if it is longer (what a killed run
/// wrote after its restart file), with a note; a note too if it is shorter (records missing).
fn open_continued(path: &Path, recorded: Option<u64>, notes: &mut Vec<String>) -> Result<OneFile> {
    let io = |e| Error::io(path, e);
    let file = OpenOptions::new().create(true).append(true).open(path).map_err(io)?;
    let mut len = file.metadata().map_err(io)?.len();
    match recorded {
        Some(n) if len > n => {
            file.set_len(n).map_err(io)?;
            notes.push(format!(
                "{}: cut from {len} to {n} bytes, the length the restart file records (records written after it are dropped)",
                path.display()
            ));
            len = n;
        }
        Some(n) if len < n && len > 0 => notes.push(format!(
            "{}: {len} bytes, shorter than the {n} bytes the restart file records: records before the restart are missing",
            path.display()
        )),
        _ => {}
    }
    Ok(OneFile { file, len })
}

/// Write `text` to `path` through `<path>.tmp` and a rename: readers and a crash of the process
/// see the old file or the new one, never a part; if the write fails (disk full), the old file
/// stays as it was and the temporary file is removed.
pub fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let res = (|| {
        let mut f = File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = res {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
}

/// A `.pvd` collection kept open: each new entry is written over the closing tags, followed by
/// them (in one write), so the file is complete after every save and writing it costs O(1) per
/// entry.
struct Pvd {
    file: File,
    tail_at: u64,
}

impl Pvd {
    /// Open the collection at `path` into `slot` unless it is open. A `continuing` writer keeps
    /// the entries of the first `recorded` bytes (all if unknown) and drops any after them.
    fn open<'a>(
        slot: &'a mut Option<Pvd>,
        path: &Path,
        continuing: bool,
        recorded: Option<u64>,
        notes: &mut Vec<String>,
    ) -> Result<&'a mut Pvd> {
        if let Some(pvd) = slot {
            return Ok(pvd);
        }
        let io = |e| Error::io(path, e);
        let existing = if continuing { std::fs::read(path).ok() } else { None };
        let mut file = OpenOptions::new().create(true).truncate(false).read(true).write(true).open(path).map_err(io)?;
        // where the closing tags start: `recorded` bytes in (entries written after them, by a
        // killed run, overwrote them), or the end of the file
        let tail = vtk::PVD_TAIL.as_bytes();
        let head = vtk::pvd_head();
        let tail_at = existing.as_deref().and_then(|t| {
            let at = match recorded {
                Some(n) => (n as usize).checked_sub(tail.len()).filter(|&at| at <= t.len())?,
                None => t.len().checked_sub(tail.len()).filter(|&at| t[at..] == *tail)?,
            };
            (at >= head.len() && t.starts_with(head.as_bytes()) && t[..at].ends_with(b"\n")).then_some(at)
        });
        let len = existing.as_ref().map_or(0, Vec::len);
        let tail_at = match tail_at {
            Some(at) => {
                if len > at + tail.len() {
                    notes.push(format!("{}: entries written after the restart file are dropped", path.display()));
                }
                at as u64
            }
            None => {
                if len > 0 {
                    notes.push(format!(
                        "{}: does not end as the restart file records; a new collection is started",
                        path.display()
                    ));
                }
                head.len() as u64
            }
        };
        // the file as kept, complete at every moment: head and entries, then the closing tags
        if tail_at == head.len() as u64 {
            file.seek(SeekFrom::Start(0)).map_err(io)?;
            file.write_all(format!("{head}{}", vtk::PVD_TAIL).as_bytes()).map_err(io)?;
        } else {
            file.seek(SeekFrom::Start(tail_at)).map_err(io)?;
            file.write_all(tail).map_err(io)?;
        }
        file.set_len(tail_at + tail.len() as u64).map_err(io)?;
        Ok(slot.insert(Pvd { file, tail_at }))
    }

    /// Add an entry; returns the file's new length.
    fn add(&mut self, path: &Path, t: f64, entry: &str) -> Result<u64> {
        let io = |e| Error::io(path, e);
        let line = vtk::pvd_entry(t, entry);
        let record = format!("{line}{}", vtk::PVD_TAIL);
        self.file.seek(SeekFrom::Start(self.tail_at)).map_err(io)?;
        self.file.write_all(record.as_bytes()).map_err(io)?;
        self.tail_at += line.len() as u64;
        Ok(self.tail_at + vtk::PVD_TAIL.len() as u64)
    }
}

#[cfg(unix)]
fn set_executable(path: &Path) {
    use std::os::unix::fs::PermissionsExt;
    let _ = std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755));
}

#[cfg(not(unix))]
fn set_executable(_path: &Path) {}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;
    use crate::particles::ParticleData;
    use crate::species::{Species, SpeciesKind};

    /// Two falling particles; data, ene and the particle VTU series every 5 steps.
    fn scene() -> Simulation {
        let mut sim = Simulation::new("w");
        sim.gravity = vec3(0.0, 0.0, -9.81);
        sim.time_step = 1e-4;
        sim.time_max = 1.0;
        let mut s = Species::new(SpeciesKind::LinearViscoelastic);
        s.density = 2000.0;
        s.contact.stiffness = 100.0;
        sim.species.push(s);
        for x in [0.2, 0.4] {
            sim.add_particle(&ParticleData { position: vec3(x, 0.5, 0.5), radius: 0.01, ..Default::default() })
                .unwrap();
        }
        sim.output.set_save_count(5);
        sim.output.fstat.file_type = FileType::NoFile;
        sim.output.particles_vtk = true;
        sim.prepare().unwrap();
        sim
    }

    fn steps(sim: &mut Simulation, w: &mut OutputWriter, n: usize) {
        for _ in 0..n {
            w.write_due(sim).unwrap();
            sim.step();
        }
    }

    fn read(dir: &Path) -> Vec<Vec<u8>> {
        ["w.data", "w.ene", "w.pvd"].iter().map(|f| std::fs::read(dir.join(f)).unwrap()).collect()
    }

    #[test]
    fn a_resumed_writer_cuts_the_files_back_to_the_restart_state() {
        let dir = tempfile::tempdir().unwrap();
        let mut sim = scene();
        let mut w = OutputWriter::new(dir.path());
        steps(&mut sim, &mut w, 12); // saves at steps 0, 5, 10
        w.sync(&mut sim).unwrap();
        let saved = restart::to_string(&sim);
        let then = read(dir.path());
        steps(&mut sim, &mut w, 10); // saves at 15 and 20, after the restart state
        w.sync(&mut sim).unwrap();
        assert_ne!(read(dir.path()), then);
        drop(w);
        // killed inside its last writes: each file ends in the middle of a record
        for f in ["w.data", "w.ene", "w.pvd"] {
            let file = OpenOptions::new().write(true).open(dir.path().join(f)).unwrap();
            file.set_len(file.metadata().unwrap().len() - 7).unwrap();
        }

        let mut resumed = restart::from_str(&saved, "w.restart").unwrap();
        let mut w = OutputWriter::new(dir.path()).appending(true);
        w.resume(&mut resumed).unwrap();
        assert_eq!(read(dir.path()), then, "cut back to the lengths the restart state records");
        let notes = w.take_notes();
        assert_eq!(notes.len(), 3, "{notes:?}");
        assert!(notes.iter().all(|n| n.contains("cut from") || n.contains("dropped")), "{notes:?}");
        // and continuing writes what the first run wrote
        let mut first = restart::from_str(&saved, "w.restart").unwrap();
        let other = tempfile::tempdir().unwrap();
        for (f, bytes) in ["w.data", "w.ene", "w.pvd"].iter().zip(&then) {
            std::fs::write(other.path().join(f), bytes).unwrap();
        }
        let mut w2 = OutputWriter::new(other.path()).appending(true);
        steps(&mut resumed, &mut w, 10);
        steps(&mut first, &mut w2, 10);
        w.sync(&mut resumed).unwrap();
        w2.sync(&mut first).unwrap();
        assert_eq!(read(dir.path()), read(other.path()));
        let ene = String::from_utf8(read(dir.path())[1].clone()).unwrap();
        assert_eq!(ene.matches("traKineticEnergy").count(), 1, "one .ene header");
    }

    /// The worker thread writes what the step would: every file byte for byte the same, the
    /// same lengths recorded, the same files listed.
    #[test]
    fn saves_written_by_the_worker_equal_those_written_in_the_step() {
        let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        // restart files (each kept) at other steps than the data: they record the lengths of
        // earlier saves
        let staggered = || {
            let mut s = scene();
            s.output.restart.save_count = 3;
            s.output.restart.file_type = FileType::MultipleFiles;
            s.output.ene.save_count = 7;
            s
        };
        let (mut here, mut there) = (staggered(), staggered());
        let mut w_here = OutputWriter::new(a.path()).background_up_to(0);
        let mut w_there = OutputWriter::new(b.path());
        steps(&mut here, &mut w_here, 23);
        steps(&mut there, &mut w_there, 23);
        assert!(w_there.worker.is_some() && w_here.worker.is_none());
        // the run loop leaves the writer a core where saves go to its thread
        assert!(w_there.writes_in_background() && !w_here.writes_in_background());
        w_here.write_final(&mut here).unwrap();
        w_there.write_final(&mut there).unwrap();
        assert_eq!(here.output, there.output);
        let names = |w: &OutputWriter, d: &Path| -> Vec<PathBuf> {
            w.files_written().iter().map(|p| p.strip_prefix(d).unwrap().to_path_buf()).collect()
        };
        assert_eq!(names(&w_here, a.path()), names(&w_there, b.path()));
        assert!(names(&w_here, a.path()).len() >= 8, "{:?}", names(&w_here, a.path()));
        for f in names(&w_here, a.path()) {
            assert_eq!(std::fs::read(a.path().join(&f)).unwrap(), std::fs::read(b.path().join(&f)).unwrap(), "{f:?}");
        }
    }

    #[test]
    fn a_failed_atomic_write_leaves_the_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.restart");
        write_atomic(&path, "old").unwrap();
        // the temporary file cannot be created: a directory is in its place
        std::fs::create_dir(dir.path().join("a.restart.tmp")).unwrap();
        let e = write_atomic(&path, "new").unwrap_err();
        assert!(e.to_string().contains("a.restart"), "{e}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
    }

    #[test]
    fn an_interrupt_restart_leaves_the_schedule_alone() {
        let dir = tempfile::tempdir().unwrap();
        let mut sim = scene();
        let mut w = OutputWriter::new(dir.path());
        steps(&mut sim, &mut w, 7);
        // the lengths of the appended files come back from the worker
        w.sync(&mut sim).unwrap();
        let before = sim.output.clone();
        let path = w.write_restart_now(&mut sim).unwrap();
        assert_eq!(path, dir.path().join("w.restart"));
        assert_eq!(sim.output, before, "counters and schedule unchanged");
        assert_eq!(w.last_restart(), Some(path.as_path()));
        // the forced end-of-run save is counted but does not move the schedule either
        w.write_final(&mut sim).unwrap();
        assert_eq!(sim.output.data.counter, before.data.counter + 1);
        assert_eq!(sim.output.data.last_saved_step, before.data.last_saved_step);
    }

    /// A small scene's saves are written on another thread: the restart file complete and equal
    /// to the state's text once the run's end waits for it, and its failure reported at the next
    /// save or at the end, naming the file (the old file stays).
    #[test]
    fn a_background_restart_is_complete_at_the_end_and_its_error_is_reported() {
        let dir = tempfile::tempdir().unwrap();
        let mut sim = scene();
        let mut w = OutputWriter::new(dir.path());
        steps(&mut sim, &mut w, 3);
        w.write_final(&mut sim).unwrap();
        let path = dir.path().join("w.restart");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), restart::to_string(&sim));

        let old = std::fs::read_to_string(&path).unwrap();
        std::fs::create_dir(dir.path().join("w.restart.tmp")).unwrap();
        steps(&mut sim, &mut w, 6); // a save at step 5 whose restart file cannot be written
        let e = w.write_final(&mut sim).unwrap_err();
        assert!(e.to_string().contains("w.restart"), "{e}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), old);
        assert_eq!(w.last_restart(), Some(path.as_path()), "the last good one (the first run's)");
    }
}
