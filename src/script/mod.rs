//! The Rhai front end: a script sets up a scene through `sim` and may define callbacks that the
//! time loop calls.
//!
//! The top level of a script is the setup (MercuryDPM's `main` plus `setupInitialConditions`).
//! Optional functions, called with `sim`:
//! * `setup_initial_conditions(sim)`: after the command-line overrides; skipped on `--restart`;
//! * `before_step(sim)`: after the drift, before the force evaluation (`actionsBeforeTimeStep`);
//! * `after_step(sim)`: after the force evaluation, `sim.time` still t_n (`actionsAfterTimeStep`);
//! * `after_solve(sim)`: once at the end of the run (`actionsAfterSolve`).
//!
//! Functions see only their arguments, so callbacks read what they need from `sim`.

pub mod api;
pub mod errors;
pub mod handles;
pub mod overrides;
pub mod rewrite;

pub use errors::ScriptError;
pub use handles::{HostContext, SimRef};

use crate::error::{Error, Result};
use crate::files::FileType;
use crate::run::StepHooks;
use crate::simulation::Simulation;
use rhai::{AST, CallFnOptions, Dynamic, Engine, FnPtr, OptimizationLevel, ParseError, ParseErrorType, Scope};
use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::rc::Rc;

/// Limits that keep a runaway script from hanging dem.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    /// Operations per call (setup, or one callback); 0 = unlimited.
    pub max_operations: u64,
    pub max_call_levels: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits { max_operations: 500_000_000, max_call_levels: 64 }
    }
}

/// A loaded script: engine, compiled AST, scope and the simulation it drives.
pub struct ScriptHost {
    pub engine: Engine,
    pub ast: AST,
    pub scope: Scope<'static>,
    pub sim: SimRef,
    /// File name used in messages.
    pub file: String,
    pub source: String,
    pub host: Rc<HostContext>,
    /// Orientations may be read at any time (the REPL), whatever the callbacks.
    pub interactive: bool,
}

/// The Rhai modules of `stdlib/`, built into the binary: `import "shapes" as shapes;`.
pub const STDLIB: [(&str, &str); 3] = [
    ("shapes", include_str!("../../stdlib/shapes.rhai")),
    ("packing", include_str!("../../stdlib/packing.rhai")),
    ("units", include_str!("../../stdlib/units.rhai")),
];

/// Create an engine with dem's API for the simulation `sim`. `import` finds the stdlib modules,
/// then files relative to `script_dir`.
pub fn new_engine(host: Rc<HostContext>, sim: &SimRef, limits: Limits, script_dir: &Path) -> Engine {
    let mut engine = Engine::new();
    api::register(&mut engine, host);
    // random(a, b): MercuryDPM's generator of this simulation, reproducible run to run
    let s = sim.clone();
    engine.register_fn("random", move |a: Dynamic, b: Dynamic| -> handles::RResult<f64> {
        let (a, b) = (handles::num(&a, "a")?, handles::num(&b, "b")?);
        s.write(|s| Ok(s.rng.uniform(a, b)))
    });
    engine.set_max_operations(limits.max_operations);
    engine.set_max_call_levels(limits.max_call_levels);
    engine.set_max_expr_depths(256, 256);
    engine.set_max_string_size(64 << 20);
    engine.set_max_array_size(50_000_000);
    engine.set_max_map_size(1_000_000);
    engine.on_print(print_line);
    engine.on_debug(|s, src, pos| eprintln!("{}:{pos}: {s}", src.unwrap_or("script")));
    let mut stdlib = rhai::module_resolvers::StaticModuleResolver::new();
    for (name, src) in STDLIB {
        let mut ast = engine.compile(src).unwrap_or_else(|e| panic!("stdlib/{name}.rhai does not compile: {e}"));
        ast.set_source(format!("stdlib/{name}.rhai"));
        let module = rhai::Module::eval_ast_as_new(Scope::new(), &ast, &engine)
            .unwrap_or_else(|e| panic!("stdlib/{name}.rhai does not load: {e}"));
        stdlib.insert(name, module);
    }
    let mut resolvers = rhai::module_resolvers::ModuleResolversCollection::new();
    resolvers.push(stdlib);
    resolvers.push(ScriptDirResolver(rhai::module_resolvers::FileModuleResolver::new_with_path(script_dir)));
    engine.set_module_resolver(resolvers);
    engine
}

/// Set by [`ignore_closed_stdout`].
static IGNORE_CLOSED_STDOUT: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// From now on, script output to a closed stdout (`dem run ... | head`) is dropped and the run
/// goes on, instead of `println!`'s panic. The command line sets this; embedded, the output goes
/// through `println!`, which test harnesses capture.
pub fn ignore_closed_stdout() {
    IGNORE_CLOSED_STDOUT.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// Print a line of the script's output on stdout (see [`ignore_closed_stdout`]).
pub fn print_line(s: &str) {
    if SILENT.load(std::sync::atomic::Ordering::Relaxed) {
        return;
    }
    if IGNORE_CLOSED_STDOUT.load(std::sync::atomic::Ordering::Relaxed) {
        use std::io::Write;
        let _ = writeln!(std::io::stdout(), "{s}");
    } else {
        println!("{s}");
    }
}

/// Scripts' `print` and `log` write nothing (the ranks of a decomposed run but rank 0, which run
/// the same script).
static SILENT: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Silence the scripts' `print` and `log` in this process ([`SILENT`]).
pub fn silence_prints() {
    SILENT.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// `import` of files: only `.rhai` files in the script's directory and below (relative paths
/// without `..`), so a script cannot read other files through `import`.
struct ScriptDirResolver(rhai::module_resolvers::FileModuleResolver);

impl ScriptDirResolver {
    /// Refuse paths outside the script's directory as not found (the message says where modules
    /// may be).
    fn check(path: &str, pos: rhai::Position) -> std::result::Result<(), Box<rhai::EvalAltResult>> {
        let p = Path::new(path);
        if p.is_absolute() || p.components().any(|c| matches!(c, std::path::Component::ParentDir)) {
            return Err(Box::new(rhai::EvalAltResult::ErrorModuleNotFound(path.to_string(), pos)));
        }
        Ok(())
    }
}

impl rhai::ModuleResolver for ScriptDirResolver {
    fn resolve(
        &self,
        engine: &Engine,
        source: Option<&str>,
        path: &str,
        pos: rhai::Position,
    ) -> std::result::Result<Rc<rhai::Module>, Box<rhai::EvalAltResult>> {
        Self::check(path, pos)?;
        self.0.resolve(engine, source, path, pos)
    }

    fn resolve_raw(
        &self,
        engine: &Engine,
        global: &mut rhai::GlobalRuntimeState,
        scope: &mut Scope,
        path: &str,
        pos: rhai::Position,
    ) -> std::result::Result<Rc<rhai::Module>, Box<rhai::EvalAltResult>> {
        Self::check(path, pos)?;
        self.0.resolve_raw(engine, global, scope, path, pos)
    }
}

/// Compile `source`. If Rhai rejects an assignment whose target contains a call
/// (`sim.species(0).dissipation = 0.5`), compile it [rewritten](rewrite::rewrite_assignments)
/// through a temporary instead: the handles are shared, so the assignment still changes the
/// simulation.
pub fn compile_lenient(engine: &Engine, source: &str) -> std::result::Result<AST, ParseError> {
    match engine.compile(source) {
        Err(e) if matches!(*e.0, ParseErrorType::AssignmentToInvalidLHS(_)) => {
            let fixed = rewrite::rewrite_assignments(source);
            if fixed == source {
                return Err(e);
            }
            engine.compile(&fixed).map_err(|e2| match *e2.0 {
                ParseErrorType::AssignmentToInvalidLHS(_) => e,
                _ => e2,
            })
        }
        other => other,
    }
}

/// The scope every script starts with: `sim` and the FileType constants.
pub fn base_scope(sim: &SimRef) -> Scope<'static> {
    let mut scope = Scope::new();
    scope.push("sim", sim.clone());
    for t in FileType::ALL {
        scope.push_constant(t.as_str(), t);
    }
    scope.push_constant("INF", f64::INFINITY);
    scope
}

impl ScriptHost {
    /// Compile a script from a file and run its top level. `overrides` are `--set NAME=VALUE`.
    pub fn load_file(
        path: &Path,
        out_dir: &Path,
        overrides: &[(String, String)],
        limits: Limits,
    ) -> std::result::Result<Self, ScriptError> {
        let file = path.display().to_string();
        let source = crate::io::read_text(path).map_err(|e| match e {
            Error::Io { source, .. } => ScriptError::plain(&file, format!("cannot read the script: {source}")),
            Error::Parse { line, msg, .. } => {
                let mut err = ScriptError::plain(&file, msg);
                err.line = u32::try_from(line).ok();
                err
            }
            other => ScriptError::plain(&file, other.to_string()),
        })?;
        Self::load_source(&file, &source, out_dir, overrides, limits)
    }

    /// As [`ScriptHost::load_file`] with the source given.
    pub fn load_source(
        file: &str,
        source: &str,
        out_dir: &Path,
        overrides: &[(String, String)],
        limits: Limits,
    ) -> std::result::Result<Self, ScriptError> {
        let host = Rc::new(HostContext { out_dir: out_dir.to_path_buf(), ..HostContext::default() });
        let default_name = Path::new(file).file_stem().and_then(|s| s.to_str()).unwrap_or("dem").to_string();
        let sim = SimRef::new(Simulation::new(&default_name));
        let script_dir = Path::new(file).parent().map(Path::to_path_buf).unwrap_or_default();
        let mut engine = new_engine(host.clone(), &sim, limits, &script_dir);
        engine.set_optimization_level(OptimizationLevel::None);
        let compiled = compile_lenient(&engine, source).map_err(|e| ScriptError::from_parse(file, source, &e));
        engine.set_optimization_level(OptimizationLevel::Simple);
        let mut ast = overrides::apply(&engine, compiled?, overrides).map_err(|m| ScriptError::plain(file, m))?;
        ast.set_source(file);
        let mut scope = base_scope(&sim);
        let ran = engine.run_ast_with_scope(&mut scope, &ast);
        sim.refresh_masses_after_call();
        ran.map_err(|e| ScriptError::from_eval(file, source, &e))?;
        Ok(ScriptHost {
            engine,
            ast,
            scope,
            sim,
            file: file.to_string(),
            source: source.to_string(),
            host,
            interactive: false,
        })
    }

    /// The shared simulation.
    pub fn simulation(&self) -> &Rc<RefCell<Simulation>> {
        &self.sim.0
    }

    /// Whether the script defines `name(sim)`.
    pub fn has_callback(&self, name: &str) -> bool {
        self.ast.iter_functions().any(|f| f.name == name && f.params.len() == 1)
    }

    /// Call `name(sim)` if the script defines it.
    pub fn call(&mut self, name: &str) -> std::result::Result<(), ScriptError> {
        if !self.has_callback(name) {
            return Ok(());
        }
        self.call_value(name).map(|_| ())
    }

    /// The number `name(sim)` returns (an integer or a float); an error naming the function
    /// if the script does not define it or it returns something else.
    pub fn call_number(&mut self, name: &str) -> std::result::Result<f64, ScriptError> {
        if !self.has_callback(name) {
            return Err(ScriptError::plain(&self.file, format!("the script defines no function {name}(sim)")));
        }
        let v = self.call_value(name)?;
        v.as_float()
            .or_else(|_| v.as_int().map(|i| i as f64))
            .map_err(|t| ScriptError::plain(&self.file, format!("{name}(sim) must return a number, it returned a {t}")))
    }

    fn call_value(&mut self, name: &str) -> std::result::Result<Dynamic, ScriptError> {
        let opts = CallFnOptions::new().eval_ast(false).rewind_scope(true);
        let ran =
            self.engine.call_fn_with_options::<Dynamic>(opts, &mut self.scope, &self.ast, name, (self.sim.clone(),));
        self.sim.refresh_masses_after_call();
        ran.map_err(|e| {
            let mut err = ScriptError::from_eval(&self.file, &self.source, &e);
            // the limits of operations and call depth stop a call without a position
            if err.line.is_none() {
                err.message.push_str(&format!(" (in {name}(sim))"));
            }
            err
        })
    }

    /// Hooks for the time loop. A script whose callbacks run while or after it steps may read
    /// the particles' orientations, so they are integrated
    /// ([`crate::simulation::Simulation::orientation_observed`]).
    pub fn hooks(&mut self) -> ScriptHooks<'_> {
        let (before, after) = (self.has_callback("before_step"), self.has_callback("after_step"));
        let observed = self.interactive || before || after || self.has_callback("after_solve");
        self.sim.0.borrow_mut().orientation_observed |= observed;
        ScriptHooks { before, after, host: self }
    }

    /// Evaluate interactive input in the script's scope: variables persist from line to line,
    /// the script's functions can be called, and functions defined here join them (so typing
    /// `fn after_step(sim) { … }` sets the callback). `name` labels error messages.
    pub fn eval_line(&mut self, name: &str, code: &str) -> std::result::Result<Dynamic, ScriptError> {
        let ast = compile_lenient(&self.engine, code).map_err(|e| ScriptError::from_parse(name, code, &e))?;
        self.ast = self.ast.merge(&ast.clone_functions_only());
        let program = self.ast.clone_functions_only().merge(&ast);
        let value = self.engine.eval_ast_with_scope::<Dynamic>(&mut self.scope, &program);
        self.sim.refresh_masses_after_call();
        value.map_err(|e| ScriptError::from_eval(name, code, &e))
    }

    /// A value as the script's `to_debug` shows it (so dem's types print as `(1, 2, 3)`, not
    /// as a Rust type name).
    pub fn display(&self, value: &Dynamic) -> String {
        FnPtr::new("to_debug")
            .and_then(|f| f.call::<String>(&self.engine, &self.ast, (value.clone(),)))
            .unwrap_or_else(|_| value.to_string())
    }

    /// Names a user may type: the script's variables and functions, and every function and
    /// property the engine has registered (for completion).
    pub fn known_names(&self) -> Vec<String> {
        let mut names: Vec<String> = self.scope.iter_raw().map(|(n, ..)| n.to_string()).collect();
        names.extend(self.ast.iter_functions().map(|f| f.name.to_string()));
        for sig in self.engine.gen_fn_signatures(false) {
            let name = sig.split('(').next().unwrap_or_default();
            let name = name.strip_prefix("get$").or_else(|| name.strip_prefix("set$")).unwrap_or(name);
            if name.chars().next().is_some_and(|c| c.is_alphabetic() || c == '_')
                && name.chars().all(|c| c.is_alphanumeric() || c == '_')
            {
                names.push(name.to_string());
            }
        }
        names.sort();
        names.dedup();
        names
    }

    /// An engine error of a run of this script, located: a check of the whole scene names the
    /// particles, walls or boundaries it is about, and where the script added the first becomes
    /// the error's location (`file:line: error: ...`), the others are noted below; other errors
    /// are located in the script file.
    pub fn explain(&self, e: &Error) -> String {
        let Error::Invalid { param, .. } = e else { return format!("{}: error: {e}", self.file) };
        let origins = self.host.origins.borrow();
        let named = origins.named_in(param);
        let mut out = match named.first() {
            Some((_, at)) => format!("{at}: error: {e}"),
            None => format!("{}: error: {e}", self.file),
        };
        for (what, at) in named.iter().skip(1) {
            out.push_str(&format!("\n  {what} was added at {at}"));
        }
        out
    }

    /// Output directory for relative paths.
    pub fn out_dir(&self) -> PathBuf {
        self.host.out_dir.clone()
    }
}

/// The script's `before_step` / `after_step` as [`StepHooks`].
pub struct ScriptHooks<'a> {
    host: &'a mut ScriptHost,
    before: bool,
    after: bool,
}

impl StepHooks for ScriptHooks<'_> {
    fn wants_before_step(&self) -> bool {
        self.before
    }
    fn before_step(&mut self, _sim: &RefCell<Simulation>) -> Result<()> {
        self.host.call("before_step").map_err(|e| Error::Run(e.to_string()))
    }
    fn wants_after_step(&self) -> bool {
        self.after
    }
    fn after_step(&mut self, _sim: &RefCell<Simulation>) -> Result<()> {
        self.host.call("after_step").map_err(|e| Error::Run(e.to_string()))
    }
}
