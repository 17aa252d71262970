//! The fuzz loop: makes each input, runs the target's loader under
//! `catch_unwind`, measures its peak allocation and time against the
//! target's bounds, saves every input that panics or breaks a bound, and
//! sums up the run.

use crate::alloc;
use crate::targets::{self, Inputs, Target, Work};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Distinct error messages kept; beyond, messages are only counted.
const MAX_DISTINCT: usize = 20_000;

/// Hard cap on live bytes during an image iteration (the largest bound,
/// 4096² pixels, is 6.8 GB; the machine must survive a leak past it).
const IMAGE_HARD_CAP: usize = 8 << 30;

/// An iteration running this many times its time bound is stopped by the
/// watchdog (its input saved), so a hang cannot stall the run.
const WATCHDOG_FACTOR: u32 = 20;

/// The input being run, for the allocator's hard cap and the watchdog.
static CURRENT: Mutex<Option<(PathBuf, Vec<u8>)>> = Mutex::new(None);
/// When the running iteration started (ms since the run began; 0 = idle),
/// and its watchdog limit in ms.
static STARTED_MS: AtomicU64 = AtomicU64::new(0);
static LIMIT_MS: AtomicU64 = AtomicU64::new(u64::MAX);
/// The last panic's message and location, set by the panic hook.
static PANIC: Mutex<Option<String>> = Mutex::new(None);

/// Called by the allocator when a request would pass the hard cap.
pub fn over_hard_cap(request: usize, live: usize) {
    stop(&format!(
        "allocation of {request} bytes with {live} live passes the hard cap"
    ));
}

fn stop(why: &str) -> ! {
    if let Ok(g) = CURRENT.try_lock() {
        if let Some((path, bytes)) = g.as_ref() {
            let _ = std::fs::write(path, bytes);
            eprintln!("fuzz: {why}; input saved to {}", path.display());
        }
    }
    eprintln!("fuzz: stopping: {why}");
    std::process::abort();
}

/// Run options.
pub struct Options {
    /// Iterations per target.
    pub iterations: u64,
    /// Iterations per image target in `all` (default: `iterations`).
    pub image_iterations: Option<u64>,
    /// The RNG seed; iteration `i` uses stream `i` of it, so any iteration
    /// can be replayed alone.
    pub seed: u64,
    /// Where failing inputs are saved.
    pub crash_dir: PathBuf,
    /// Largest image side the image targets generate (default 4096).
    pub max_side: usize,
    /// Progress lines.
    pub verbose: bool,
}

/// What a run found.
#[derive(Default)]
pub struct Summary {
    iterations: u64,
    ok: u64,
    errors: u64,
    distinct: BTreeMap<String, u64>,
    other_errors: u64,
    failures: Vec<String>,
    peak: usize,
    peak_len: usize,
    worst_mem_ratio: f64,
    slowest: Duration,
    worst_time_ratio: f64,
    max_bytes_per_pixel: f64,
    largest_image: usize,
    elapsed: Duration,
}

impl Summary {
    /// `true` when no input panicked or broke a bound.
    pub fn clean(&self) -> bool {
        self.failures.is_empty()
    }

    fn print(&self, target: &str) {
        let mib = |b: usize| b as f64 / (1u64 << 20) as f64;
        println!(
            "target {target}: {} iterations in {:.1} s, {} ok, {} errors ({} distinct messages{}), {} panics or bound violations",
            self.iterations,
            self.elapsed.as_secs_f64(),
            self.ok,
            self.errors,
            self.distinct.len(),
            if self.other_errors > 0 { format!(", {} beyond the first {MAX_DISTINCT}", self.other_errors) } else { String::new() },
            self.failures.len()
        );
        println!(
            "  peak allocation {:.2} MiB (input of {} bytes); worst peak/bound {:.3}; slowest {:.1} ms; worst time/bound {:.3}",
            mib(self.peak),
            self.peak_len,
            self.worst_mem_ratio,
            self.slowest.as_secs_f64() * 1e3,
            self.worst_time_ratio
        );
        if self.largest_image > 0 {
            println!(
                "  largest decoded image {} pixels; most bytes per pixel (images ≥ 65536 px) {:.1}",
                self.largest_image, self.max_bytes_per_pixel
            );
        }
        let mut common: Vec<_> = self.distinct.iter().collect();
        common.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
        for (m, n) in common.iter().take(6) {
            println!("  {n:>9} × {}", shorten(m));
        }
        for f in &self.failures {
            println!("  FAILURE: {f}");
        }
    }
}

fn shorten(m: &str) -> String {
    let one: String = m.replace('\n', " ");
    if one.chars().count() > 160 {
        format!("{}…", one.chars().take(160).collect::<String>())
    } else {
        one
    }
}

/// Installs the panic hook (records instead of printing) and the watchdog.
pub fn install(run_start: Instant) {
    std::panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "(non-string payload)".into());
        let at = info
            .location()
            .map(|l| format!("{}:{}", l.file(), l.line()))
            .unwrap_or_default();
        if let Ok(mut p) = PANIC.lock() {
            p.get_or_insert(format!("{msg} at {at}"));
        }
    }));
    std::thread::spawn(move || loop {
        std::thread::sleep(Duration::from_millis(200));
        let started = STARTED_MS.load(Relaxed);
        if started != 0 {
            let now = run_start.elapsed().as_millis() as u64 + 1;
            if now.saturating_sub(started) > LIMIT_MS.load(Relaxed) {
                stop("an iteration ran past the watchdog limit (hang?)");
            }
        }
    });
}

/// Runs `iterations` inputs of `target`, with work files in `work`.
pub fn run(target: &Target, work: &Path, o: &Options, run_start: Instant) -> Summary {
    let mut s = Summary::default();
    let iterations = match (&target.inputs, o.image_iterations) {
        (Inputs::Images { .. }, Some(n)) => n,
        _ => o.iterations,
    };
    let path = work.join(target.file_name);
    let work_prefix = format!("{}", path.display());
    let t0 = Instant::now();
    for i in 0..iterations {
        let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
        rng.set_stream(i);
        let input = match &target.inputs {
            Inputs::Mutate { .. } => targets::mutated_input(&mut rng, target),
            Inputs::Images { .. } => targets::image_input(&mut rng, o.max_side),
        };
        let saved = o.crash_dir.join(format!(
            "{}-seed{}-iter{i}.bin",
            target.name.replace(':', "_"),
            o.seed
        ));
        let (mut w, outcome, dt, peak) = run_one(target, &path, &input, &saved, run_start, false);
        s.iterations += 1;
        let len = input.len();
        if w.detectors == 0 && w.pixels > 0 && outcome.as_ref().is_ok_and(|r| r.is_ok()) {
            w.detectors = 0;
        }
        let mem_bound = target.mem_bound(len, w);
        let time_bound = target.time_bound(w);
        let mut failure = None;
        match outcome {
            Err(panic) => failure = Some(format!("panic: {panic}")),
            Ok(Ok(())) => s.ok += 1,
            Ok(Err(m)) => {
                s.errors += 1;
                let m = m.replace(&work_prefix, "<file>");
                if let Some(n) = s.distinct.get_mut(&m) {
                    *n += 1;
                } else if s.distinct.len() < MAX_DISTINCT {
                    s.distinct.insert(m, 1);
                } else {
                    s.other_errors += 1;
                }
            }
        }
        if failure.is_none() && peak > mem_bound {
            failure = Some(format!("peak allocation {peak} bytes > bound {mem_bound}"));
        }
        if failure.is_none() && dt > time_bound {
            // Parser iterations are timed in wall time (cheap); one over its
            // bound is run again in CPU time, so that a busy machine's
            // scheduling does not count as the parser's.
            let (_, _, cpu, _) = run_one(target, &path, &input, &saved, run_start, true);
            if cpu > time_bound {
                failure = Some(format!("took {cpu:?} of CPU > bound {time_bound:?}"));
            }
        }
        if let Some(f) = failure {
            let _ = std::fs::create_dir_all(&o.crash_dir);
            let _ = std::fs::write(&saved, &input);
            s.failures.push(format!(
                "iteration {i} ({len} bytes): {f}; input saved to {}",
                saved.display()
            ));
        }
        if peak > s.peak {
            s.peak = peak;
            s.peak_len = len;
        }
        s.worst_mem_ratio = s.worst_mem_ratio.max(peak as f64 / mem_bound as f64);
        s.slowest = s.slowest.max(dt);
        s.worst_time_ratio = s
            .worst_time_ratio
            .max(dt.as_secs_f64() / time_bound.as_secs_f64());
        if w.detectors > 0 {
            s.largest_image = s.largest_image.max(w.pixels);
            if w.pixels >= 65536 {
                s.max_bytes_per_pixel = s.max_bytes_per_pixel.max(peak as f64 / w.pixels as f64);
            }
        }
        if o.verbose && iterations >= 10 && (i + 1) % (iterations / 10) == 0 {
            eprintln!(
                "fuzz {}: {}/{iterations} ({:.0} s), {} failures",
                target.name,
                i + 1,
                t0.elapsed().as_secs_f64(),
                s.failures.len()
            );
        }
    }
    s.elapsed = t0.elapsed();
    s.print(&target.name);
    s
}

type Outcome = Result<Result<(), String>, String>;

/// Runs one input: writes it to `path`, runs the loader, returns what the
/// iteration did, its outcome (outer `Err`: a panic), time and peak bytes.
/// Time is process CPU time for image targets or when `cpu`, else wall time.
fn run_one(
    target: &Target,
    path: &Path,
    input: &[u8],
    saved: &Path,
    run_start: Instant,
    cpu: bool,
) -> (Work, Outcome, Duration, usize) {
    if let Err(e) = std::fs::write(path, input) {
        eprintln!("fuzz: cannot write {}: {e}", path.display());
        std::process::exit(2);
    }
    *CURRENT.lock().expect("not poisoned") = Some((saved.to_path_buf(), input.to_vec()));
    let limit = target.time_bound(Work {
        pixels: 4096 * 4096,
        detectors: 8,
    }) * WATCHDOG_FACTOR;
    LIMIT_MS.store(limit.as_millis() as u64, Relaxed);
    let base = alloc::current();
    let cap = match target.inputs {
        Inputs::Images { .. } => IMAGE_HARD_CAP,
        Inputs::Mutate { .. } => (4 * target.mem_bound(input.len(), Work::default())).max(1 << 30),
    };
    *PANIC.lock().expect("not poisoned") = None;
    let mut work = Work::default();
    STARTED_MS.store(run_start.elapsed().as_millis() as u64 + 1, Relaxed);
    alloc::set_hard_cap(base.saturating_add(cap));
    alloc::reset_peak();
    let cpu = cpu || matches!(target.inputs, Inputs::Images { .. });
    let (t, cpu0) = (Instant::now(), if cpu { cpu_time() } else { None });
    let r = std::panic::catch_unwind(AssertUnwindSafe(|| (target.run)(target, path, &mut work)));
    // CPU time is what other jobs on a shared machine do not inflate.
    let dt = match (cpu0, cpu_time()) {
        (Some(a), Some(b)) if cpu => b.saturating_sub(a),
        _ => t.elapsed(),
    };
    let peak = alloc::peak().saturating_sub(base);
    alloc::set_hard_cap(usize::MAX);
    STARTED_MS.store(0, Relaxed);
    let outcome = r.map_err(|_| {
        PANIC
            .lock()
            .ok()
            .and_then(|mut p| p.take())
            .unwrap_or_else(|| "panic".into())
    });
    (work, outcome, dt, peak)
}

/// CPU time of the process (user + system, all threads), from
/// `/proc/self/stat` in clock ticks of 10 ms (Linux); `None` elsewhere.
fn cpu_time() -> Option<Duration> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are the
    // 14th and 15th of the line.
    let rest = &stat[stat.rfind(')')? + 2..];
    let mut f = rest.split(' ').skip(11);
    let ticks: u64 = f.next()?.parse::<u64>().ok()? + f.next()?.parse::<u64>().ok()?;
    Some(Duration::from_millis(ticks * 10))
}

/// Runs one saved input through `target` and prints the outcome.
pub fn replay(target: &Target, work: &Path, file: &Path, run_start: Instant) -> bool {
    let input = match std::fs::read(file) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("fuzz: cannot read {}: {e}", file.display());
            return false;
        }
    };
    let path = work.join(target.file_name);
    let saved = work.join("replay.bin");
    let (w, outcome, dt, peak) = run_one(target, &path, &input, &saved, run_start, true);
    let bound = target.mem_bound(input.len(), w);
    println!(
        "{}: {:?}; peak {peak} bytes (bound {bound}); {dt:?} (bound {:?})",
        file.display(),
        outcome,
        target.time_bound(w)
    );
    outcome.is_ok() && peak <= bound && dt <= target.time_bound(w)
}
