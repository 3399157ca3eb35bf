//! `dem repl [SCRIPT]`: load a script's setup without running it, then type Rhai and commands.
//!
//! The logic sits in [`ReplSession`], whose [`ReplSession::execute`] takes one complete input
//! (a Rhai snippet, possibly several lines, or a `:command`) and returns what to show; the
//! rustyline loop (a terminal) and the plain loop (stdin piped: no prompt, no colours) both
//! drive it, and so do the tests.
//!
//! Rhai input runs in the script's scope, so the script's variables and functions are there and
//! new ones persist. Assignments Rhai rejects because their target contains a call
//! (`sim.species(0).dissipation = 0.5`) are [rewritten](crate::script::rewrite) through a
//! temporary handle.

use super::ScriptOptions;
use super::plot::plot_file;
use crate::io::{OutputWriter, ene, restart};
use crate::math::format;
use crate::run::{RunControl, run};
use crate::script::{Limits, ScriptHost, overrides, rewrite};
use crate::tc_table;
use rhai::Dynamic;
use rustyline::completion::{Completer, FilenameCompleter, Pair};
use rustyline::error::ReadlineError;
use rustyline::highlight::Highlighter;
use rustyline::hint::HistoryHinter;
use rustyline::history::DefaultHistory;
use rustyline::validate::{ValidationContext, ValidationResult, Validator};
use rustyline::{CompletionType, Config, Editor, Helper, Hinter};
use std::borrow::Cow;
use std::io::{BufRead, IsTerminal};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

#[derive(clap::Args, Debug)]
pub struct ReplArgs {
    /// The Rhai script whose setup is loaded (its time loop is not run); none: an empty scene
    pub script: Option<PathBuf>,
    #[command(flatten)]
    pub opts: ScriptOptions,
    /// Worker threads for the force loop (default: all cores)
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
}

/// The commands: name, arguments, what it does (for `:help` and completion).
pub const COMMANDS: [(&str, &str, &str); 13] = [
    (":run", "[T]", "run to time T (default: tmax); Ctrl-C stops and keeps the state"),
    (":step", "[N]", "run N time steps (default 1)"),
    (":state", "", "time, particles, contacts and energies"),
    (":tc", "", "collision time and restitution of each species pair and wall"),
    (":plot", "ene COLUMN [FILE]", "plot a .ene column against time (FILE .png or .svg)"),
    (":save", "FILE", "write a restart file (dem run --restart FILE continues it)"),
    (":set", "[NAME=VALUE]", "override a constant of the script and rebuild; no argument: list them"),
    (":reset", "", "rebuild the scene from the script as loaded"),
    (":reload", "[FILE]", "re-read the script from disk and rebuild (or load FILE)"),
    (":load", "FILE", "load another script"),
    (":clear", "", "forget the --set overrides and rebuild"),
    (":help", "", "this list"),
    (":quit", "", "leave (also Ctrl-D)"),
];

/// What one input produced.
#[derive(Clone, Debug, PartialEq)]
pub enum Output {
    Nothing,
    /// A value or a message, for stdout.
    Text(String),
    /// An error, for stderr; the session goes on.
    Error(String),
    Quit,
}

/// The script a session was built from.
#[derive(Clone, Debug)]
struct Source {
    /// None: the empty scene of `dem repl` without a script.
    path: Option<PathBuf>,
    text: String,
}

/// What Ctrl-C (or SIGTERM) does in a REPL process: the first stops the work in progress (a
/// `:run` after its current step, Rhai input at its next operation) and the session goes on;
/// with nothing in progress, or at a second signal before the work stopped, the process leaves.
/// (At a terminal prompt Ctrl-C is a key, not a signal: it discards the line.)
#[derive(Debug, Default)]
pub struct Interrupt {
    /// Set by the signal; the time loop polls it.
    pub stop: Arc<AtomicBool>,
    /// A command or Rhai input is being executed.
    busy: AtomicBool,
    /// The time loop is running: callbacks must not be cut off mid-step, so the loop stops
    /// after the step instead.
    in_run: AtomicBool,
}

impl Interrupt {
    /// Install the signal handler (once per process) for this interrupt.
    pub fn install(self: &Arc<Self>) {
        let i = self.clone();
        let _ = ctrlc::set_handler(move || {
            if i.busy.load(Ordering::SeqCst) && !i.stop.swap(true, Ordering::SeqCst) {
                return;
            }
            std::process::exit(130);
        });
    }
}

/// A REPL session: the loaded script, its output writer and the interrupt flags.
pub struct ReplSession {
    host: ScriptHost,
    source: Source,
    overrides: Vec<(String, String)>,
    out: PathBuf,
    limits: Limits,
    writer: OutputWriter,
    interrupt: Arc<Interrupt>,
    /// Show a progress bar during `:run` (terminal sessions).
    pub show_progress: bool,
}

impl ReplSession {
    /// Load `script` (or an empty scene) with the `--set` overrides and output directory of
    /// `opts`; `interrupt` is what Ctrl-C sets.
    pub fn new(script: Option<&Path>, opts: &ScriptOptions, interrupt: Arc<Interrupt>) -> Result<Self, String> {
        let source = read_source(script)?;
        let out = opts.out.clone().unwrap_or_else(|| PathBuf::from("."));
        let limits = Limits { max_operations: opts.max_ops, ..Limits::default() };
        let host = build(&source, &opts.set, &out, limits, &interrupt)?;
        Ok(ReplSession {
            writer: OutputWriter::new(&out),
            host,
            source,
            overrides: opts.set.clone(),
            out,
            limits,
            interrupt,
            show_progress: false,
        })
    }

    /// The loaded script (engine, scope, simulation).
    pub fn host(&self) -> &ScriptHost {
        &self.host
    }

    /// One line about what is loaded, and where to find help.
    pub fn banner(&self) -> String {
        format!("{}. :help lists the commands", self.summary())
    }

    /// One line about what is loaded.
    pub fn summary(&self) -> String {
        let s = self.host.simulation().borrow();
        let from = self.source.path.as_ref().map_or_else(|| "an empty scene".to_string(), |p| p.display().to_string());
        format!(
            "{} from {from}: {}, {}, {} species; t = {}, tmax = {}",
            s.name,
            plural(s.particles.len(), "particle"),
            plural(s.walls.len(), "wall"),
            s.species.len(),
            format::g(s.time, 6),
            format::g(s.time_max, 6)
        )
    }

    /// Names for Tab completion (besides the commands): the script's variables and functions,
    /// dem's functions and properties.
    pub fn completion_names(&self) -> Vec<String> {
        let mut names = self.host.known_names();
        names.extend(crate::script::api::species_property_names().map(str::to_string));
        names.sort();
        names.dedup();
        names
    }

    /// Execute one complete input: a `:command` or Rhai code.
    pub fn execute(&mut self, input: &str) -> Output {
        self.interrupt.stop.store(false, Ordering::SeqCst);
        self.interrupt.busy.store(true, Ordering::SeqCst);
        let out = self.execute_inner(input);
        self.interrupt.busy.store(false, Ordering::SeqCst);
        out
    }

    fn execute_inner(&mut self, input: &str) -> Output {
        let trimmed = input.trim();
        if trimmed.is_empty() {
            return Output::Nothing;
        }
        if let Some(command) = trimmed.strip_prefix(':') {
            return self.command(command);
        }
        match self.host.eval_line("input", input) {
            Ok(v) if v.is_unit() => Output::Nothing,
            Ok(v) => Output::Text(self.host.display(&v)),
            Err(e) => Output::Error(e.to_string()),
        }
    }

    fn command(&mut self, command: &str) -> Output {
        let mut words = command.split_whitespace();
        let name = words.next().unwrap_or_default();
        let args: Vec<&str> = words.collect();
        let result = match name {
            "run" | "r" => self.run_command(&args),
            "step" | "s" => self.step_command(&args),
            "state" => Ok(self.state()),
            "tc" => Ok(self.tc()),
            "plot" => self.plot(&args),
            "save" => self.save(&args),
            "set" => self.set(&args),
            "reset" => self.rebuild(self.source.clone(), self.overrides.clone(), "rebuilt"),
            "reload" if args.is_empty() => read_source(self.source.path.as_deref())
                .and_then(|s| self.rebuild(s, self.overrides.clone(), "reloaded")),
            "reload" | "load" => self.load(&args),
            "clear" => self.rebuild(self.source.clone(), Vec::new(), "rebuilt without overrides"),
            "help" | "h" | "?" => Ok(help()),
            "quit" | "q" | "exit" => return Output::Quit,
            _ => Err(format!(
                "unknown command ':{name}'; the commands are {}",
                COMMANDS.iter().map(|c| c.0).collect::<Vec<_>>().join(" ")
            )),
        };
        match result {
            Ok(text) if text.is_empty() => Output::Nothing,
            Ok(text) => Output::Text(text),
            Err(e) => Output::Error(e),
        }
    }

    fn run_command(&mut self, args: &[&str]) -> Result<String, String> {
        let (t, t_max) = {
            let s = self.host.simulation().borrow();
            (s.time, s.time_max)
        };
        let mut note = String::new();
        let until = match args {
            [] => t_max,
            [a] => {
                let u =
                    a.parse::<f64>().ok().filter(|u| u.is_finite()).ok_or(format!(":run T: '{a}' is not a time"))?;
                if u > t_max {
                    self.host.simulation().borrow_mut().time_max = u;
                    note = format!(" (tmax raised from {} to {})", format::g(t_max, 6), format::g(u, 6));
                }
                u
            }
            _ => return Err(":run takes at most one argument, the time to run to".into()),
        };
        if until <= t {
            return Ok(format!(
                "already at t = {} (tmax = {}); :run T goes further",
                format::g(t, 6),
                format::g(t_max, 6)
            ));
        }
        let text = self.advance(Some(until), None)?;
        Ok(text + note.as_str())
    }

    fn step_command(&mut self, args: &[&str]) -> Result<String, String> {
        let n = match args {
            [] => 1,
            [a] => a.parse::<u64>().map_err(|_| format!(":step N: '{a}' is not a number of steps"))?,
            _ => return Err(":step takes one argument, the number of steps".into()),
        };
        let (t, t_max) = {
            let s = self.host.simulation().borrow();
            (s.time, s.time_max)
        };
        if t >= t_max {
            return Ok(format!("at tmax = {}; raise sim.time_max (or :run T) to go further", format::g(t_max, 6)));
        }
        self.advance(None, Some(n))
    }

    /// Run the time loop to `until` or for `max_steps` steps; Ctrl-C stops it after a step.
    fn advance(&mut self, until: Option<f64>, max_steps: Option<u64>) -> Result<String, String> {
        let sim = self.host.simulation().clone();
        let (t0, dt, t_end) = {
            let s = sim.borrow();
            (s.time, s.time_step, until.unwrap_or(s.time_max))
        };
        let steps = max_steps.unwrap_or_else(|| if dt > 0.0 { ((t_end - t0) / dt).ceil().max(0.0) as u64 } else { 0 });
        let bar = super::run::progress_bar(steps, self.show_progress);
        let mut progress = |t: f64| {
            bar.set_position(if dt > 0.0 { ((t - t0) / dt) as u64 } else { 0 });
            bar.set_message(format!("{t:.4}"));
        };
        let mut ctl = RunControl {
            until,
            max_steps,
            stop: Some(self.interrupt.stop.clone()),
            restart_on_stop: false,
            progress: Some(&mut progress),
            ..Default::default()
        };
        self.interrupt.in_run.store(true, Ordering::SeqCst);
        let result = run(&sim, &mut self.writer, &mut self.host.hooks(), &mut ctl);
        self.interrupt.in_run.store(false, Ordering::SeqCst);
        bar.finish_and_clear();
        let summary = result.map_err(|e| format!("error: {e} (the state is that of the step that failed)"))?;
        let s = sim.borrow();
        let mut text = format!(
            "t = {} after {} in {:.3} s",
            format::g(s.time, 6),
            plural(summary.steps as usize, "step"),
            summary.wall_seconds
        );
        if summary.stopped {
            text = format!("stopped by Ctrl-C at t = {}; the state is kept", format::g(s.time, 6));
        } else if summary.reached_end {
            text.push_str(&format!(" (tmax = {})", format::g(s.time_max, 6)));
        }
        drop(s);
        if summary.reached_end && summary.steps > 0 {
            self.host.call("after_solve").map_err(|e| e.to_string())?;
        }
        if summary.reached_end
            && let Some(files) = super::run::files_summary(&self.writer)
        {
            text.push('\n');
            text.push_str(&files);
        }
        Ok(text)
    }

    fn state(&self) -> String {
        let s = self.host.simulation().borrow();
        let e = s.energies();
        let pair_contacts = s.contacts.pair_touch.iter().filter(|&&t| t).count();
        // + 0.0 turns -0 into 0
        let g = |v: f64| format::g(v + 0.0, 6);
        let c = e.center_of_mass;
        format!(
            "{}: t = {}, {} of dt = {}, tmax = {}\n\
             {}, {}, {}, {} species\n\
             contacts: {} particle-particle, {} particle-wall{}\n\
             energy (J): kinetic {}, rotational {}, gravitational {}, elastic {}, total {}\n\
             centre of mass (m): ({}, {}, {})",
            s.name,
            g(s.time),
            plural(s.steps as usize, "step"),
            g(s.time_step),
            g(s.time_max),
            plural(s.particles.len(), "particle"),
            plural(s.walls.len(), "wall"),
            plural(s.boundaries.len(), "periodic boundary"),
            s.species.len(),
            pair_contacts,
            s.contacts.wall_contacts.len(),
            if s.forces_valid() { "" } else { " (forces not evaluated yet)" },
            g(e.kinetic),
            g(e.rotational),
            g(e.gravitational),
            g(e.elastic),
            g(e.total()),
            g(c.x),
            g(c.y),
            g(c.z)
        )
    }

    fn tc(&self) -> String {
        let s = self.host.simulation().borrow();
        tc_table::format_table(&s, &tc_table::collision_table(&s))
    }

    fn plot(&self, args: &[&str]) -> Result<String, String> {
        let usage = || format!(":plot ene COLUMN [FILE.png|FILE.svg]; the columns are {}", ene::COLUMNS.join(" "));
        let (column, file) = match args {
            ["ene", column] => (*column, None),
            ["ene", column, file] => (*column, Some(*file)),
            _ => return Err(usage()),
        };
        let name = self.host.simulation().borrow().name.clone();
        let input = self.out.join(format!("{name}.ene"));
        if !input.exists() {
            return Err(format!(
                "no {}: it is written during :run when sim.ene_file.file_type = ONE_FILE",
                input.display()
            ));
        }
        // default: <name>_<column>.png next to the .ene file
        let output = file.map(|f| self.host.host.resolve(f));
        let written = plot_file(&input, "time", &[column.to_string()], output.as_deref())?;
        Ok(format!("wrote {}", written.display()))
    }

    fn save(&self, args: &[&str]) -> Result<String, String> {
        let [file] = args else { return Err(":save FILE: give the restart file to write".into()) };
        let path = self.host.host.resolve(file);
        let text = restart::to_string(&self.host.simulation().borrow());
        crate::io::writer::write_atomic(&path, &text).map_err(|e| e.to_string())?;
        Ok(format!("wrote {}", path.display()))
    }

    fn set(&mut self, args: &[&str]) -> Result<String, String> {
        if args.is_empty() {
            return Ok(self.constants());
        }
        let mut next = self.overrides.clone();
        for a in args {
            let (n, v) = super::parse_assignment(a)?;
            next.retain(|(m, _)| *m != n);
            next.push((n, v));
        }
        self.rebuild(self.source.clone(), next, "rebuilt")
    }

    /// The script's top-level constants with literal values, and the overrides in force.
    fn constants(&self) -> String {
        let Ok(ast) = compile_unoptimized(&self.source.text) else { return String::new() };
        let declared = overrides::declared(&ast);
        if declared.is_empty() {
            return "the script declares no top-level constants with literal values".into();
        }
        let lines: Vec<String> = declared
            .iter()
            .map(|(n, _, v)| match self.overrides.iter().find(|(m, _)| m == n) {
                Some((_, o)) => format!("{n} = {o}   (set; the script says {v})"),
                None => format!("{n} = {v}"),
            })
            .collect();
        lines.join("\n")
    }

    fn load(&mut self, args: &[&str]) -> Result<String, String> {
        let [file] = args else { return Err(":load FILE: give the script to load".into()) };
        let source = read_source(Some(Path::new(file)))?;
        let same = self.source.path.as_deref() == Some(Path::new(file));
        let keep = if same { self.overrides.clone() } else { Vec::new() };
        let dropped = !same && !self.overrides.is_empty();
        let mut text = self.rebuild(source, keep, "loaded")?;
        if dropped {
            text.push_str("\n(the --set overrides of the previous script were dropped)");
        }
        Ok(text)
    }

    /// Build a new session state from `source`; on failure the current one stays.
    fn rebuild(&mut self, source: Source, overrides: Vec<(String, String)>, what: &str) -> Result<String, String> {
        let host = build(&source, &overrides, &self.out, self.limits, &self.interrupt)?;
        self.host = host;
        self.source = source;
        self.overrides = overrides;
        self.writer = OutputWriter::new(&self.out);
        Ok(format!("{what} {}", self.summary()))
    }
}

/// Compile without optimisation, so the top-level constants are still literal declarations.
fn compile_unoptimized(source: &str) -> Result<rhai::AST, rhai::ParseError> {
    let mut engine = rhai::Engine::new_raw();
    engine.set_optimization_level(rhai::OptimizationLevel::None);
    crate::script::compile_lenient(&engine, source)
}

fn read_source(path: Option<&Path>) -> Result<Source, String> {
    match path {
        None => Ok(Source { path: None, text: String::new() }),
        Some(p) => std::fs::read_to_string(p)
            .map(|text| Source { path: Some(p.to_path_buf()), text })
            .map_err(|e| format!("{}: cannot read the script: {e}", p.display())),
    }
}

/// Run a script's top level and `setup_initial_conditions`, and let Ctrl-C stop runaway input.
fn build(
    source: &Source,
    overrides: &[(String, String)],
    out: &Path,
    limits: Limits,
    interrupt: &Arc<Interrupt>,
) -> Result<ScriptHost, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create the output directory {}: {e}", out.display()))?;
    let file = source.path.as_ref().map_or_else(|| "repl".to_string(), |p| p.display().to_string());
    let mut host = ScriptHost::load_source(&file, &source.text, out, overrides, limits).map_err(|e| e.to_string())?;
    host.call("setup_initial_conditions").map_err(|e| e.to_string())?;
    // what is typed may read any particle's orientation between runs
    host.interactive = true;
    let i = interrupt.clone();
    host.engine.on_progress(move |_| {
        (i.stop.load(Ordering::Relaxed) && !i.in_run.load(Ordering::Relaxed))
            .then(|| Dynamic::from("interrupted by Ctrl-C"))
    });
    Ok(host)
}

fn plural(n: usize, what: &str) -> String {
    if n == 1 {
        format!("1 {what}")
    } else if let Some(stem) = what.strip_suffix('y') {
        format!("{n} {stem}ies")
    } else {
        format!("{n} {what}s")
    }
}

fn help() -> String {
    let mut out = String::from(
        "Type Rhai to change the scene, e.g. sim.species(0).dissipation = 0.5 or\n\
         sim.particles()[0].velocity = vec3(0, 1, 0); variables persist, and input continues\n\
         over lines until the brackets balance. Commands:\n",
    );
    for (name, args, what) in COMMANDS {
        out.push_str(&format!("  {:<26}{what}\n", format!("{name} {args}")));
    }
    out.pop();
    out
}

/// Completion of the word before `pos`: commands at the start of a line, .ene columns after
/// `:plot ene`, else names (`sim.num_p` → `num_particles`). Returns the word start and the
/// candidates.
pub fn complete(line: &str, pos: usize, names: &[String]) -> (usize, Vec<String>) {
    let before = &line[..pos];
    let trimmed = before.trim_start();
    if trimmed.starts_with(':') && !trimmed.contains(char::is_whitespace) {
        let start = pos - trimmed.len();
        return (start, COMMANDS.iter().map(|c| c.0).filter(|c| c.starts_with(trimmed)).map(str::to_string).collect());
    }
    let start = before
        .char_indices()
        .rev()
        .find(|(_, c)| !(c.is_alphanumeric() || *c == '_'))
        .map_or(0, |(i, c)| i + c.len_utf8());
    let word = &before[start..];
    if trimmed.starts_with(":plot") {
        let candidates = if trimmed.split_whitespace().count() <= 2 && !trimmed.contains(" ene ") {
            vec!["ene".to_string()].into_iter().filter(|c| c.starts_with(word)).collect()
        } else {
            ene::COLUMNS.iter().filter(|c| c.starts_with(word)).map(|c| c.to_string()).collect()
        };
        return (start, candidates);
    }
    if word.is_empty() && !before.ends_with('.') {
        return (pos, Vec::new());
    }
    (start, names.iter().filter(|n| n.starts_with(word)).cloned().collect())
}

/// rustyline's helper: completion, history hints, multi-line input until brackets balance.
#[derive(Helper, Hinter)]
struct ReplHelper {
    names: Vec<String>,
    files: FilenameCompleter,
    #[rustyline(Hinter)]
    hinter: HistoryHinter,
}

impl Completer for ReplHelper {
    type Candidate = Pair;

    fn complete(&self, line: &str, pos: usize, ctx: &rustyline::Context<'_>) -> rustyline::Result<(usize, Vec<Pair>)> {
        let head = line[..pos].trim_start();
        if [":load ", ":reload ", ":save "].iter().any(|c| head.starts_with(c)) {
            return self.files.complete(line, pos, ctx);
        }
        let (start, words) = complete(line, pos, &self.names);
        Ok((start, words.into_iter().map(|w| Pair { display: w.clone(), replacement: w }).collect()))
    }
}

impl Highlighter for ReplHelper {
    fn highlight_hint<'h>(&self, hint: &'h str) -> Cow<'h, str> {
        Cow::Owned(format!("\x1b[2m{hint}\x1b[0m"))
    }
}

impl Validator for ReplHelper {
    fn validate(&self, ctx: &mut ValidationContext) -> rustyline::Result<ValidationResult> {
        let input = ctx.input();
        Ok(if input.trim_start().starts_with(':') || rewrite::is_complete(input) {
            ValidationResult::Valid(None)
        } else {
            ValidationResult::Incomplete
        })
    }
}

/// The history file: `$XDG_STATE_HOME/dem/history`, else `~/.dem_history`.
fn history_path() -> Option<PathBuf> {
    if let Some(state) = std::env::var_os("XDG_STATE_HOME").filter(|s| !s.is_empty()) {
        let dir = PathBuf::from(state).join("dem");
        return std::fs::create_dir_all(&dir).ok().map(|_| dir.join("history"));
    }
    std::env::var_os("HOME").filter(|s| !s.is_empty()).map(|h| PathBuf::from(h).join(".dem_history"))
}

pub fn main(args: ReplArgs) -> i32 {
    super::run::exit_code_in_pool(args.threads, || repl(&args))
}

fn repl(args: &ReplArgs) -> i32 {
    let interrupt = Arc::new(Interrupt::default());
    interrupt.install();
    let mut session = match ReplSession::new(args.script.as_deref(), &args.opts, interrupt) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            return 2;
        }
    };
    if std::io::stdin().is_terminal() {
        session.show_progress = true;
        interactive(&mut session)
    } else {
        piped(&mut session, std::io::stdin().lock())
    }
}

/// Show an output; true if the session ends.
fn emit(out: Output) -> bool {
    match out {
        Output::Nothing => {}
        Output::Text(t) => println!("{t}"),
        Output::Error(e) => eprintln!("{e}"),
        Output::Quit => return true,
    }
    false
}

fn interactive(session: &mut ReplSession) -> i32 {
    let config = Config::builder()
        .auto_add_history(true)
        .history_ignore_space(true)
        .max_history_size(10_000)
        .map(|b| b.completion_type(CompletionType::List).build());
    let mut rl = match config.and_then(Editor::<ReplHelper, DefaultHistory>::with_config) {
        Ok(rl) => rl,
        Err(e) => {
            eprintln!("cannot start the line editor ({e}); reading lines plainly");
            return piped(session, std::io::stdin().lock());
        }
    };
    rl.set_helper(Some(ReplHelper {
        names: session.completion_names(),
        files: FilenameCompleter::new(),
        hinter: HistoryHinter::new(),
    }));
    let history = history_path();
    if let Some(h) = &history {
        let _ = rl.load_history(h);
    }
    println!("{}", session.banner());
    loop {
        match rl.readline("dem> ") {
            Ok(line) => {
                if emit(session.execute(&line)) {
                    break;
                }
                if let Some(h) = rl.helper_mut() {
                    h.names = session.completion_names();
                }
            }
            Err(ReadlineError::Interrupted) => println!("(Ctrl-C: input discarded; Ctrl-D or :quit leaves)"),
            Err(ReadlineError::Eof) => break,
            Err(e) => {
                eprintln!("{e}");
                break;
            }
        }
    }
    if let Some(h) = &history {
        let _ = rl.save_history(h);
    }
    0
}

/// Read complete inputs from a non-terminal: lines join until the brackets balance. Returns 1 if
/// any input failed (all are still run), else 0.
pub fn piped(session: &mut ReplSession, input: impl BufRead) -> i32 {
    let mut failed = false;
    let mut pending = String::new();
    let mut handle = |text: &str, failed: &mut bool| {
        let out = session.execute(text);
        *failed |= matches!(out, Output::Error(_));
        emit(out)
    };
    for line in input.lines() {
        let line = match line {
            Ok(l) => l,
            Err(e) => {
                eprintln!("cannot read the input: {e}");
                return 1;
            }
        };
        if pending.is_empty() && line.trim_start().starts_with(':') {
            if handle(&line, &mut failed) {
                return i32::from(failed);
            }
            continue;
        }
        if !pending.is_empty() {
            pending.push('\n');
        }
        pending.push_str(&line);
        if rewrite::is_complete(&pending) {
            let text = std::mem::take(&mut pending);
            if handle(&text, &mut failed) {
                return i32::from(failed);
            }
        }
    }
    if !pending.trim().is_empty() {
        handle(&pending, &mut failed);
    }
    i32::from(failed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn completion_of_commands_names_and_columns() {
        let names: Vec<String> = ["num_particles", "num_walls", "species", "sim"].map(String::from).to_vec();
        assert_eq!(complete(":re", 3, &names), (0, vec![":reset".to_string(), ":reload".to_string()]));
        assert_eq!(complete("sim.num_p", 9, &names), (4, vec!["num_particles".to_string()]));
        assert_eq!(complete("x = sim.", 8, &names).1.len(), 4);
        assert_eq!(complete(":plot ene traK", 14, &names), (10, vec!["traKineticEnergy".to_string()]));
        assert_eq!(complete(":plot e", 7, &names), (6, vec!["ene".to_string()]));
        assert_eq!(complete("let a = ", 8, &names), (8, vec![]));
    }

    #[test]
    fn plurals() {
        assert_eq!(plural(1, "wall"), "1 wall");
        assert_eq!(plural(2, "periodic boundary"), "2 periodic boundaries");
        assert_eq!(plural(0, "particle"), "0 particles");
    }
}
