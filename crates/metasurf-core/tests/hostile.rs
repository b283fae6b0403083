//! Hostile inputs for the particle-file readers (BGEO, legacy VTK, VTU) and the scene parser: a
//! seeded mutation test.
//!
//! What it checks: mutants of valid seed files (the repository's samples in `data/` and small
//! hand-made files that reach every branch: ASCII and BINARY VTK with point, field and cell data,
//! ascii / raw / zlib VTU, a BGEO with int, vector, float and string attributes, every built-in
//! scene and a `[files]` one; base64 VTUs, inline and appended, are optional seeds, left out with
//! a note where the reader refuses them) go through the parser, which must
//! - not panic;
//! - not hang: a mutant that takes more than 5 s fails;
//! - not ask for a huge allocation: the worker's address space is capped at [`MEM_CAP_MIB`], so
//!   a single request of more than about 2 GiB fails, Rust aborts, and the abort is recorded;
//! - when it returns `Ok`, hold only finite positions within ±`MAX_COORDINATE` (scenes: the
//!   values `validate` promises);
//! - when it returns `Err`, say so in a message that starts with the file name it was given
//!   (`name: place: message`; scene errors read `invalid scene <origin>: …`, so for them the
//!   origin must appear followed by `:`).
//!
//! How it works: one test per reader (`bgeo`, `vtk`, `vtu`, `scene`), so they run in parallel
//! (two at a time on two cores: about 16 s in all). Each test supervises a worker: this same test
//! binary, re-run on that one test with `HOSTILE_WORKER` set. The worker makes the mutants in
//! order, prints a line as it starts each one and one for each failure. A worker that dies (an
//! abort on a refused allocation, a stack overflow) or is silent for 5 s (a hang; it is killed)
//! is charged to the mutant it had started, and a fresh worker resumes after it, so one run
//! reports every failure class, not just the first. A worker rather than a `#[global_allocator]`
//! that refuses large requests plus a watchdog thread that aborts: the workspace forbids unsafe
//! code (`GlobalAlloc` is an unsafe trait), and an in-process abort would end the run before
//! anything was reported.
//!
//! Mutant `i` of a run is a pure function of (reader, run seed, i): a seed file picked by weight,
//! then (two times in three) one format-aware edit on the pristine seed — a number token set to an
//! extreme or moved by one, a BGEO header word or attribute field or a VTU appended-data header
//! set to 0x7fffffff and the like, a VTU attribute replaced or prepended, a `>` or `"` removed,
//! a line (the VTK `POINTS` line in particular) deleted or repeated, a VTK type word swapped, a
//! coordinate made NaN or infinite — followed by up to three blind edits: bit flips, bytes set to
//! 0x00 / 0xFF / 0x7F / 0x80, truncation, a chunk duplicated, inserted or removed. Half of the
//! blind edits land in the file's header. Each test makes mutants for `HOSTILE_SECONDS` (default
//! 8) seconds of wall time, and at least [`MIN_MUTANTS`]; with `--nocapture` it prints how many
//! mutants each seed had, how many the parser accepted, and the slowest.
//!
//! Reproduce: the run seed is printed first; failures are grouped into classes (a panic's
//! location, an abort's message, …), and the first [`SHOWN`] and the first of each class are
//! printed with their index and the edits that made them, their mutants saved under
//! `target/hostile-failures/` (named `<reader>-<seed>-<index>-<seed file>`). Rerun exactly one
//! mutant, under the same limits and then in-process (for a backtrace):
//!
//! ```text
//! HOSTILE_SEED=<seed> HOSTILE_ONLY=<reader>:<index> \
//!     cargo test --release -p metasurf-core --test hostile -- --nocapture
//! ```
//!
//! `HOSTILE_SEED` fixes the run seed (otherwise it comes from the clock); `HOSTILE_SECONDS` sets
//! the time per reader, for longer campaigns. `HOSTILE_DUMP_SEEDS=<dir>` writes the seeds each
//! reader accepts into `<dir>/<reader>/` instead of testing: the starting corpora of the
//! coverage-guided fuzz targets in `fuzz/` (`scripts/fuzz.sh`). What counts as behaving lives
//! in `tests/promises/mod.rs`, which the fuzz targets share.

mod promises;

use metasurf_core::scene::BUILTIN;
use promises::{Problem, Reader};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::{BufRead, BufReader, Read, Write};
use std::ops::Range;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::sync::OnceLock;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// A mutant that runs longer than this is a hang.
const HANG: Duration = Duration::from_secs(5);
/// A worker gets this long to start (build its seeds) before its first mutant.
const STARTUP: Duration = Duration::from_secs(60);
/// Mutants per reader at least, however long they take.
const MIN_MUTANTS: u64 = 300;
/// Default wall time per reader, in seconds, for making more mutants than that.
const DEFAULT_SECONDS: f64 = 8.0;
/// The worker's address-space cap: its own footprint (about 140 MiB) with room to spare, plus
/// 2 GiB, so that a single request above about 2 GiB fails.
const MEM_CAP_MIB: u64 = 2048 + 256;
/// Failures printed in full (besides the first of each class); all are counted and classified.
const SHOWN: usize = 20;
/// The environment variable that makes the test binary a worker for one reader.
const WORKER: &str = "HOSTILE_WORKER";
/// The prefix of the worker's report lines (its stdout also carries libtest's own lines).
const TAG: &str = "@hostile";

#[test]
fn bgeo() {
    run(Reader::Bgeo);
}

#[test]
fn vtk() {
    run(Reader::Vtk);
}

#[test]
fn vtu() {
    run(Reader::Vtu);
}

#[test]
fn scene() {
    run(Reader::Scene);
}

thread_local! {
    /// The last panic on this thread, as the quiet panic hook recorded it.
    static LAST_PANIC: RefCell<Option<(String, String)>> = const { RefCell::new(None) };
}

/// Replaces the panic hook by one that records the panic (location, message) instead of
/// printing it: thousands of expected-to-be-caught panics would bury the report.
fn quiet_panics() {
    std::panic::set_hook(Box::new(|info| {
        let mut at = info
            .location()
            .map(|l| format!("{}:{}:{}", l.file(), l.line(), l.column()))
            .unwrap_or_default();
        // A panic in the standard library (capacity overflow, an index out of range): name the
        // crate's function that called it, from a backtrace (slow, but such panics are rare).
        if !at.contains("metasurf-core") {
            let trace = std::backtrace::Backtrace::force_capture().to_string();
            let caller = trace.lines().find_map(|l| {
                let symbol = l.trim().split_once(": ")?.1;
                symbol.starts_with("metasurf_core::").then(|| symbol.to_string())
            });
            if let Some(f) = caller {
                at = format!("{at} in {f}");
            }
        }
        let record = (at, payload_text(info.payload()));
        LAST_PANIC.with(|p| *p.borrow_mut() = Some(record));
    }));
}

fn payload_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(a non-string panic payload)".into())
}

/// Parses one mutant: whether the parser accepted it, and the promise it broke, if any.
fn check(reader: Reader, bytes: &[u8], name: &str) -> (bool, Option<Problem>) {
    match catch_unwind(AssertUnwindSafe(|| reader.parse(bytes, name))) {
        Ok((result, problem)) => (result.is_ok(), problem),
        Err(payload) => {
            let (at, message) = LAST_PANIC
                .with(|p| p.borrow_mut().take())
                .unwrap_or_else(|| (String::new(), payload_text(&*payload)));
            // The class: where, and what (up to any quoted input, numbers made N).
            let what = message.split(['`', '\n']).next().unwrap_or("");
            let what: String = digits_to_n(what).chars().take(80).collect();
            (false, Some(Problem::new(format!("panic at {at}: {}", what.trim_end()), message)))
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The test: supervise workers, then report.

/// Which mutants a test runs: indices from `start`, below `end`, at least up to `min_end`, and
/// more while `seconds` of wall time are not used up.
#[derive(Debug, Clone, Copy)]
struct Plan {
    start: u64,
    end: u64,
    min_end: u64,
    seconds: f64,
}

#[derive(Debug)]
struct Failure {
    index: u64,
    problem: Problem,
}

/// What the workers of one test did.
#[derive(Debug, Default)]
struct Outcome {
    mutants: u64,
    failures: Vec<Failure>,
    workers: usize,
    peak_vm_kib: u64,
    /// Per seed: mutants, and how many of them the parser accepted (from the workers that
    /// finished).
    per_seed: Vec<(u64, u64)>,
    /// The slowest mutant (microseconds, index), of the workers that finished.
    slowest: (u64, u64),
}

fn run(reader: Reader) {
    if let Some(dir) = std::env::var_os("HOSTILE_DUMP_SEEDS") {
        dump_seeds(reader, &PathBuf::from(dir));
        return;
    }
    if let Ok(w) = std::env::var(WORKER) {
        if w == reader.name() {
            work(reader);
        }
        return;
    }
    let plan = match only() {
        Some((r, i)) if r == reader => Plan { start: i, end: i + 1, min_end: i + 1, seconds: 0.0 },
        Some(_) => return,
        None => Plan { start: 0, end: u64::MAX, min_end: MIN_MUTANTS, seconds: seconds() },
    };
    let seed = run_seed();
    eprintln!("hostile {}: HOSTILE_SEED={seed}", reader.name());
    let seeds = seeds(reader);
    for s in &seeds {
        if let Some(why) = &s.refused {
            eprintln!("hostile {}: optional seed {} left out: {why}", reader.name(), s.name);
        }
    }
    let t0 = Instant::now();
    let out = supervise(reader, seed, plan);
    let secs = t0.elapsed().as_secs_f64();
    eprintln!(
        "hostile {}: seed {seed}: {} mutants of {} seed files in {secs:.1} s ({} worker(s), \
         peak address space {} MiB), {} failure(s)",
        reader.name(),
        out.mutants,
        seeds.iter().filter(|s| s.refused.is_none()).count(),
        out.workers,
        if out.peak_vm_kib > 0 { (out.peak_vm_kib / 1024).to_string() } else { "?".into() },
        out.failures.len()
    );
    let counts: Vec<String> = (out.per_seed.iter().zip(&seeds))
        .filter(|(_, s)| s.refused.is_none())
        .map(|((n, ok), s)| format!("{} {n} ({ok} accepted)", s.name))
        .collect();
    eprintln!("  mutants per seed (by the workers that finished): {}", counts.join(", "));
    let (us, slow) = out.slowest;
    eprintln!("  slowest mutant: #{slow}, {:.1} ms", us as f64 / 1000.0);
    if out.failures.is_empty() {
        return;
    }
    let report = report(reader, seed, &seeds, &out.failures);
    if plan.end == plan.start + 1 && !out.failures[0].problem.class.starts_with("hang") {
        // HOSTILE_ONLY: parse it once more in this process, so that a panic or an abort comes
        // with the default hook's backtrace (and can be caught in a debugger).
        eprintln!("{report}\nhostile {}: parsing #{} in-process:", reader.name(), plan.start);
        let m = mutant(reader, &seeds, seed, plan.start);
        let (result, _) = reader.parse(&m.bytes, &seeds[m.seed].name);
        eprintln!("  in-process result: {result:?}");
    }
    panic!("{report}");
}

/// Runs the plan in workers, a fresh one after each that dies or hangs.
fn supervise(reader: Reader, seed: u64, plan: Plan) -> Outcome {
    let deadline = Instant::now() + Duration::from_secs_f64(plan.seconds);
    let mut out = Outcome::default();
    let mut next = plan.start;
    while next < plan.end && (next < plan.min_end || Instant::now() < deadline) {
        let left = deadline.saturating_duration_since(Instant::now());
        let mut worker = spawn_worker(reader, seed, Plan { start: next, ..plan }, left);
        out.workers += 1;
        let (tx, rx) = mpsc::channel();
        let stdout = worker.stdout.take().expect("the worker's stdout is piped");
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let mut stderr = worker.stderr.take().expect("the worker's stderr is piped");
        let stderr = std::thread::spawn(move || {
            let mut v = Vec::new();
            let _ = stderr.read_to_end(&mut v);
            String::from_utf8_lossy(&v).into_owned()
        });
        // Follow the reports until the worker ends or falls silent mid-mutant.
        let (mut current, mut since, mut done) = (None, Instant::now(), None);
        let hung = loop {
            let patience = if current.is_some() { HANG } else { STARTUP };
            match rx.recv_timeout(patience.saturating_sub(since.elapsed())) {
                Ok(line) => {
                    let Some(rest) = line.strip_prefix(TAG) else { continue };
                    let words: Vec<&str> = rest.trim_start().splitn(3, ' ').collect();
                    let index = || words.get(1).and_then(|w| w.parse::<u64>().ok());
                    match words[0] {
                        "begin" => (current, since) = (index(), Instant::now()),
                        "fail" => {
                            let (class, detail) =
                                words.get(2).and_then(|r| r.split_once('\t')).unwrap_or_default();
                            out.failures.push(Failure {
                                index: index().expect("a failure names its mutant"),
                                problem: Problem::new(unescape(class), unescape(detail)),
                            });
                        }
                        "done" => {
                            done = index();
                            let mut rest = words.get(2).unwrap_or(&"").split(' ');
                            let mut number = || rest.next().and_then(|w| w.parse().ok());
                            let peak = number().unwrap_or(0);
                            out.peak_vm_kib = out.peak_vm_kib.max(peak);
                            if let (Some(i), Some(us)) = (number(), number()) {
                                out.slowest = out.slowest.max((us, i));
                            }
                            let counts = rest.filter_map(|w| {
                                let (n, ok) = w.split_once('/')?;
                                Some((n.parse::<u64>().ok()?, ok.parse::<u64>().ok()?))
                            });
                            for (k, (n, ok)) in counts.enumerate() {
                                if out.per_seed.len() <= k {
                                    out.per_seed.resize(k + 1, (0, 0));
                                }
                                out.per_seed[k].0 += n;
                                out.per_seed[k].1 += ok;
                            }
                        }
                        _ => {}
                    }
                }
                Err(RecvTimeoutError::Timeout) => break true,
                Err(RecvTimeoutError::Disconnected) => break false,
            }
        };
        if hung {
            let _ = worker.kill();
        }
        let status = worker.wait().expect("wait for the worker");
        let stderr = stderr.join().unwrap_or_default();
        match (done, current) {
            (Some(n), _) if !hung && status.success() => {
                out.mutants = n - plan.start;
                break;
            }
            (_, Some(i)) => {
                let problem = if hung {
                    Problem::new(format!("hang (no result after {} s)", HANG.as_secs()), "")
                } else {
                    // Stderr says why (e.g. "memory allocation of N bytes failed", "thread
                    // 'bgeo' has overflowed its stack"); the quiet hook keeps panics off it.
                    let lines: Vec<&str> = stderr
                        .lines()
                        .filter(|l| !l.trim().is_empty() && !l.starts_with("note: "))
                        .take(2)
                        .collect();
                    let why = lines.join(" / ");
                    Problem::new(format!("worker died ({status}): {}", digits_to_n(&why)), why)
                };
                out.failures.push(Failure { index: i, problem });
                next = i + 1;
                out.mutants = next - plan.start;
            }
            (_, None) => panic!(
                "the {} worker ended before its first mutant ({status}{}): {stderr}",
                reader.name(),
                if hung { ", silent" } else { "" }
            ),
        }
    }
    out
}

/// Starts this test binary as a worker on `plan`, its address space capped (Unix).
fn spawn_worker(reader: Reader, seed: u64, plan: Plan, run_for: Duration) -> Child {
    let exe = std::env::current_exe().expect("the test binary's path");
    let mut cmd = if cfg!(unix) {
        // Cap the address space (KiB) and switch off core dumps, then become the test binary.
        let mut c = Command::new("sh");
        c.arg("-c")
            .arg(r#"ulimit -v "$0" 2>/dev/null; ulimit -c 0 2>/dev/null; exec "$@""#)
            .arg((MEM_CAP_MIB * 1024).to_string())
            .arg(&exe);
        c
    } else {
        Command::new(&exe)
    };
    cmd.args([reader.name(), "--exact", "--test-threads=1", "--quiet"])
        .env(WORKER, reader.name())
        .env("HOSTILE_SEED", seed.to_string())
        .env("HOSTILE_START", plan.start.to_string())
        .env("HOSTILE_END", plan.end.to_string())
        .env("HOSTILE_MIN_END", plan.min_end.to_string())
        .env("HOSTILE_RUN_MS", run_for.as_millis().to_string())
        .env_remove("HOSTILE_ONLY")
        .env("RUST_BACKTRACE", "0")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start a worker")
}

/// The worker: runs the mutants of its plan and reports on stdout (not captured by libtest).
fn work(reader: Reader) {
    quiet_panics();
    let var = |k: &str| -> u64 {
        std::env::var(k).ok().and_then(|v| v.parse().ok()).unwrap_or_else(|| panic!("{k} unset"))
    };
    let (seed, start, end, min_end) =
        (var("HOSTILE_SEED"), var("HOSTILE_START"), var("HOSTILE_END"), var("HOSTILE_MIN_END"));
    let until = Instant::now() + Duration::from_millis(var("HOSTILE_RUN_MS"));
    let seeds = seeds(reader);
    let mut out = std::io::stdout().lock();
    let mut say = |line: String| {
        writeln!(out, "{TAG} {line}").and_then(|()| out.flush()).expect("report to the supervisor");
    };
    let mut i = start;
    let mut per_seed = vec![(0u64, 0u64); seeds.len()];
    let mut slowest = (0, start);
    while i < end && (i < min_end || Instant::now() < until) {
        let m = mutant(reader, &seeds, seed, i);
        say(format!("begin {i}"));
        let t = Instant::now();
        let (accepted, problem) = check(reader, &m.bytes, &seeds[m.seed].name);
        slowest = slowest.max((t.elapsed().as_micros() as u64, i));
        if let Some(p) = problem {
            say(format!("fail {i} {}\t{}", escape(&p.class), escape(&p.detail)));
        }
        per_seed[m.seed].0 += 1;
        per_seed[m.seed].1 += u64::from(accepted);
        i += 1;
    }
    let counts: Vec<String> = per_seed.iter().map(|(n, ok)| format!("{n}/{ok}")).collect();
    let (us, slow) = slowest;
    say(format!("done {i} {} {slow} {us} {}", peak_vm_kib(), counts.join(" ")));
}

/// The failures of one test: their classes, the first [`SHOWN`] and the first of each class in
/// full (the mutants saved to disk).
fn report(reader: Reader, seed: u64, seeds: &[Seed], failures: &[Failure]) -> String {
    let mut classes: BTreeMap<&str, (usize, u64)> = BTreeMap::new();
    for f in failures {
        classes.entry(&f.problem.class).or_insert((0, f.index)).0 += 1;
    }
    let dir = failure_dir();
    let _ = std::fs::create_dir_all(&dir);
    let mut s = format!(
        "hostile {}: {} failure(s) in {} class(es), run seed {seed}:\n",
        reader.name(),
        failures.len(),
        classes.len()
    );
    for (class, (n, first)) in &classes {
        let _ = writeln!(s, "  {n:>5} × {class}  (first: #{first})");
    }
    let firsts: Vec<u64> = classes.values().map(|&(_, i)| i).collect();
    let shown =
        failures.iter().enumerate().filter(|(k, f)| *k < SHOWN || firsts.contains(&f.index));
    for (_, f) in shown {
        let m = mutant(reader, seeds, seed, f.index);
        let seed_name = &seeds[m.seed].name;
        let path = dir.join(format!("{}-{seed}-{}-{seed_name}", reader.name(), f.index));
        let saved = match std::fs::write(&path, &m.bytes) {
            Ok(()) => path.display().to_string(),
            Err(e) => format!("(not saved: {e})"),
        };
        let _ = writeln!(
            s,
            "#{} {}: {}\n    {}\n    mutant of {seed_name} ({} bytes): {}\n    saved: {saved}\n    \
             reproduce: HOSTILE_SEED={seed} HOSTILE_ONLY={}:{} cargo test --release -p \
             metasurf-core --test hostile -- --nocapture",
            f.index,
            reader.name(),
            f.problem.class,
            one_line(&f.problem.detail, 300),
            m.bytes.len(),
            m.edits.join("; "),
            reader.name(),
            f.index
        );
    }
    s
}

/// `target/hostile-failures/`.
fn failure_dir() -> PathBuf {
    let tmp = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    tmp.parent().map_or(tmp.clone(), |t| t.to_path_buf()).join("hostile-failures")
}

/// Writes the seeds that `reader` accepts into `dir/<reader>/`: the fuzz targets' starting corpus.
fn dump_seeds(reader: Reader, dir: &std::path::Path) {
    let dir = dir.join(reader.name());
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    for s in seeds(reader).iter().filter(|s| s.refused.is_none()) {
        let path = dir.join(&s.name);
        std::fs::write(&path, &s.bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }
}

/// The run seed: `HOSTILE_SEED`, else from the clock (one per test process).
fn run_seed() -> u64 {
    static SEED: OnceLock<u64> = OnceLock::new();
    *SEED.get_or_init(|| {
        if let Some(s) = std::env::var("HOSTILE_SEED").ok().and_then(|s| s.trim().parse().ok()) {
            return s;
        }
        let t = SystemTime::now().duration_since(UNIX_EPOCH).unwrap_or_default();
        (t.as_nanos() as u64 ^ u64::from(std::process::id()) << 32) % 1_000_000_000
    })
}

/// Wall time per reader: `HOSTILE_SECONDS`, else [`DEFAULT_SECONDS`].
fn seconds() -> f64 {
    std::env::var("HOSTILE_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(DEFAULT_SECONDS)
}

/// `HOSTILE_ONLY=<reader>:<index>`.
fn only() -> Option<(Reader, u64)> {
    let v = std::env::var("HOSTILE_ONLY").ok()?;
    let parsed =
        v.split_once(':').and_then(|(r, i)| Some((Reader::from_name(r)?, i.parse().ok()?)));
    Some(parsed.unwrap_or_else(|| panic!("HOSTILE_ONLY={v:?}: expected <reader>:<index>")))
}

/// The worker's peak address space (Linux; 0 elsewhere).
fn peak_vm_kib() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let line = status.lines().find(|l| l.starts_with("VmPeak:"));
    line.and_then(|l| l.split_whitespace().nth(1)?.parse().ok()).unwrap_or(0)
}

/// `s` on one line, cut to `max` characters.
fn one_line(s: &str, max: usize) -> String {
    let line = escape(s);
    match line.char_indices().nth(max) {
        Some((cut, _)) => format!("{}…", &line[..cut]),
        None => line,
    }
}

fn escape(s: &str) -> String {
    s.replace('\\', "\\\\").replace('\n', "\\n").replace('\t', "\\t")
}

fn unescape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut chars = s.chars();
    while let Some(c) = chars.next() {
        if c != '\\' {
            out.push(c);
            continue;
        }
        match chars.next() {
            Some('n') => out.push('\n'),
            Some('t') => out.push('\t'),
            Some(o) => out.push(o),
            None => {}
        }
    }
    out
}

/// `s` with every run of digits replaced by `N`, to group messages that differ only in numbers.
fn digits_to_n(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        if !c.is_ascii_digit() {
            out.push(c);
        } else if !out.ends_with('N') {
            out.push('N');
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Mutants.

/// A small deterministic generator: splitmix64 to seed, xorshift64* to draw.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        Rng((z ^ (z >> 31)) | 1)
    }

    fn u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in `0..n` (n > 0).
    fn below(&mut self, n: usize) -> usize {
        (self.u64() % n as u64) as usize
    }

    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// One mutant: which seed, its bytes, and the edits that made it (for the report).
#[derive(Debug)]
struct Mutant {
    seed: usize,
    bytes: Vec<u8>,
    edits: Vec<String>,
}

/// Mutant `index` of the run `seed` for `reader`. A refused seed is drawn again, so that the
/// mutants of the others are the same whether or not the reader takes the optional seeds.
fn mutant(reader: Reader, seeds: &[Seed], seed: u64, index: u64) -> Mutant {
    let salt = (reader as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    let mut rng = Rng::new(seed ^ salt ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03));
    let total: u32 = seeds.iter().map(|s| s.weight).sum();
    let k = loop {
        let mut w = rng.below(total as usize) as u32;
        let k = seeds
            .iter()
            .position(|s| {
                let hit = w < s.weight;
                w = w.saturating_sub(s.weight);
                hit
            })
            .expect("the weights add up");
        if seeds[k].refused.is_none() {
            break k;
        }
    };
    let seed = &seeds[k];
    let mut m = Mutator { rng, seed, b: seed.bytes.clone(), edits: Vec::new() };
    let aware = m.rng.below(3) < 2 && m.format_edit(reader);
    let blind = if aware { m.rng.below(2) } else { 1 + m.rng.below(3) };
    for _ in 0..blind {
        m.blind_edit();
    }
    Mutant { seed: k, bytes: m.b, edits: m.edits }
}

/// Number tokens for the text formats (VTK, VTU): out of every integer and float range, NaN,
/// infinity, negative zero, and small counts.
const NUMBERS: [&str; 13] = [
    "-1",
    "0",
    "4294967296",
    "18446744073709551615",
    "1e308",
    "nan",
    "inf",
    "-0",
    "99999999999",
    "1",
    "3",
    "-2147483649",
    "1e-320",
];

/// Numbers for TOML values.
const TOML_NUMBERS: [&str; 11] = [
    "1e300",
    "-1",
    "0",
    "nan",
    "inf",
    "1e9",
    "18446744073709551615",
    "-inf",
    "-0.0",
    "1e-300",
    "4294967296",
];

/// The legacy-VTK data types (and a few that are not).
const VTK_TYPES: [&str; 17] = [
    "float",
    "double",
    "int",
    "unsigned_int",
    "long",
    "unsigned_long",
    "short",
    "unsigned_short",
    "char",
    "unsigned_char",
    "bit",
    "vtktypeint32",
    "vtktypeint64",
    "vtktypeuint64",
    "string",
    "vtkIdType",
    "Float32",
];

/// Attributes to put first in a VTU tag (the reader takes the first of repeated attributes).
const VTU_INSERTS: [(&str, &str); 14] = [
    ("compressor", "vtkZLibDataCompressor"),
    ("header_type", "UInt64"),
    ("header_type", "UInt32"),
    ("format", "appended"),
    ("format", "ascii"),
    ("format", "binary"),
    ("offset", "0"),
    ("offset", "99999999999"),
    ("NumberOfComponents", "0"),
    ("NumberOfComponents", "4294967296"),
    ("NumberOfPoints", "0"),
    ("NumberOfPoints", "18446744073709551615"),
    ("type", "Float64"),
    ("type", "UInt8"),
];

/// Replacement values for a VTU attribute by its name; numbers for the rest.
fn vtu_values(key: &str) -> &'static [&'static str] {
    match key {
        "header_type" => &["UInt64", "UInt32", "UInt16", "Int64", ""],
        "compressor" => {
            &["vtkZLibDataCompressor", "vtkLZ4DataCompressor", "vtkLZMADataCompressor", ""]
        }
        "format" => &["binary", "base64", "appended", "ascii", "raw", ""],
        "type" => &[
            "Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64",
            "UInt64", "Float16", "String", "",
        ],
        "byte_order" => &["BigEndian", "LittleEndian", ""],
        "encoding" => &["base64", "raw", ""],
        "Name" => &["Points", "velocity", "index", "id", ""],
        _ => &NUMBERS,
    }
}

/// Values for a binary count or size field of `width` bytes now holding `cur`.
fn field_values(width: usize, cur: u64) -> Vec<u64> {
    let mut v = vec![0, 1, cur.wrapping_add(1), cur.wrapping_sub(1)];
    match width {
        2 => v.extend([0x7fff, 0x8000, 0xffff]),
        4 => v.extend([0x7fff_ffff, 0xffff_ffff, 0x4000_0000, 0x8000_0000]),
        _ => v.extend([0x7fff_ffff, 0xffff_ffff, 0x4000_0000, u64::MAX, 1 << 63, 1 << 40]),
    }
    v
}

/// Edits one seed into a mutant.
struct Mutator<'a> {
    rng: Rng,
    seed: &'a Seed,
    b: Vec<u8>,
    edits: Vec<String>,
}

impl Mutator<'_> {
    /// One edit that knows the format, on the pristine seed; false if none applies.
    fn format_edit(&mut self, reader: Reader) -> bool {
        match reader {
            Reader::Bgeo => match self.rng.below(3) {
                0 => self.field_edit(9),
                1 => self.field_edit(usize::MAX),
                _ => self.non_finite_coordinate(),
            },
            Reader::Vtk => match self.rng.below(7) {
                0 | 1 => self.number_edit(&NUMBERS),
                2 => self.repeat_line(Some("POINTS")),
                3 => self.repeat_line(None),
                4 => self.delete_line(),
                5 => self.type_edit(),
                _ => self.non_finite_coordinate(),
            },
            Reader::Vtu => match self.rng.below(7) {
                0 => self.remove_quote_or_bracket(),
                1 | 2 => self.attribute_edit(),
                3 => self.attribute_insert(),
                4 => self.field_edit(usize::MAX) || self.base64_header_edit(),
                5 => self.number_edit(&NUMBERS),
                _ => self.non_finite_coordinate(),
            },
            Reader::Scene => match self.rng.below(4) {
                0 | 1 => self.number_edit(&TOML_NUMBERS),
                2 => self.delete_line(),
                _ => self.repeat_line(None),
            },
        }
    }

    fn text(&self, r: &Range<usize>) -> String {
        String::from_utf8_lossy(&self.b[r.clone()]).into_owned()
    }

    fn splice(&mut self, r: Range<usize>, with: &[u8], edit: String) -> bool {
        self.b.splice(r, with.iter().copied());
        self.edits.push(edit);
        true
    }

    /// A number token set to one of `extremes`, or (integers, one time in four) moved by one.
    fn number_edit(&mut self, extremes: &[&str]) -> bool {
        let seed = self.seed;
        if seed.numbers.is_empty() {
            return false;
        }
        let r = self.rng.pick(&seed.numbers).clone();
        let old = self.text(&r);
        let new = match old.parse::<i64>() {
            Ok(n) if self.rng.below(4) == 0 => {
                let step = if self.rng.below(2) == 0 { 1 } else { -1 };
                n.saturating_add(step).to_string()
            }
            _ => self.rng.pick(extremes).to_string(),
        };
        let edit = format!("number {old:?} at byte {} -> {new:?}", r.start);
        self.splice(r, new.as_bytes(), edit)
    }

    /// A text line repeated (one starting with `prefix`, if given): right after itself, or at
    /// the start of a random text line.
    fn repeat_line(&mut self, prefix: Option<&str>) -> bool {
        let seed = self.seed;
        let lines: Vec<&Range<usize>> = seed
            .lines
            .iter()
            .filter(|r| prefix.is_none_or(|p| seed.bytes[(*r).clone()].starts_with(p.as_bytes())))
            .collect();
        if lines.is_empty() {
            return false;
        }
        let r = (*self.rng.pick(&lines)).clone();
        let mut copy = self.b[r.clone()].to_vec();
        copy.push(b'\n');
        let at = if self.rng.below(2) == 0 {
            (r.end + 1).min(self.b.len())
        } else {
            self.rng.pick(&seed.lines).start
        };
        let edit = format!("line {:?} repeated at byte {at}", self.text(&r));
        self.splice(at..at, &copy, edit)
    }

    fn delete_line(&mut self) -> bool {
        let seed = self.seed;
        if seed.lines.is_empty() {
            return false;
        }
        let r = self.rng.pick(&seed.lines).clone();
        let edit = format!("line {:?} at byte {} deleted", self.text(&r), r.start);
        let end = (r.end + 1).min(self.b.len());
        self.splice(r.start..end, b"", edit)
    }

    /// A VTK data type word replaced by another (or by one that is no VTK type).
    fn type_edit(&mut self) -> bool {
        let seed = self.seed;
        let types: Vec<&Range<usize>> = seed
            .words
            .iter()
            .filter(|r| VTK_TYPES.iter().any(|t| t.as_bytes() == &seed.bytes[(*r).clone()]))
            .collect();
        if types.is_empty() {
            return false;
        }
        let r = (*self.rng.pick(&types)).clone();
        let new = *self.rng.pick(&VTK_TYPES);
        let edit = format!("type {:?} at byte {} -> {new:?}", self.text(&r), r.start);
        self.splice(r, new.as_bytes(), edit)
    }

    /// A binary count or size field (one of the first `among`) set to an extreme.
    fn field_edit(&mut self, among: usize) -> bool {
        let seed = self.seed;
        let fields = &seed.fields[..among.min(seed.fields.len())];
        if fields.is_empty() {
            return false;
        }
        let f = self.rng.pick(fields);
        let slot = &self.b[f.at..f.at + f.width];
        let mut word = [0u8; 8];
        let cur = if f.big_endian {
            word[8 - f.width..].copy_from_slice(slot);
            u64::from_be_bytes(word)
        } else {
            word[..f.width].copy_from_slice(slot);
            u64::from_le_bytes(word)
        };
        let v = *self.rng.pick(&field_values(f.width, cur));
        let bytes = if f.big_endian {
            v.to_be_bytes()[8 - f.width..].to_vec()
        } else {
            v.to_le_bytes()[..f.width].to_vec()
        };
        let edit = format!("{} at byte {} = {v:#x} (was {cur})", f.label, f.at);
        self.splice(f.at..f.at + f.width, &bytes, edit)
    }

    /// The first header word of a base64 stream (a byte count or a block count) set to an
    /// extreme: its first 12 characters (9 bytes) decoded, edited and encoded again.
    fn base64_header_edit(&mut self) -> bool {
        let seed = self.seed;
        if seed.base64.is_empty() {
            return false;
        }
        let (at, width, label) = self.rng.pick(&seed.base64);
        let Some(mut bytes) = base64_decode(&seed.bytes[*at..*at + 12]) else { return false };
        let mut word = [0u8; 8];
        word[..*width].copy_from_slice(&bytes[..*width]);
        let cur = u64::from_le_bytes(word);
        let v = *self.rng.pick(&field_values(*width, cur));
        bytes[..*width].copy_from_slice(&v.to_le_bytes()[..*width]);
        let edit = format!("base64 {label} at byte {at} = {v:#x} (was {cur})");
        self.splice(*at..*at + 12, base64_encode(&bytes).as_bytes(), edit)
    }

    /// One stored point coordinate set to NaN or an infinity.
    fn non_finite_coordinate(&mut self) -> bool {
        let Some(c) = &self.seed.coords else { return false };
        if c.count == 0 {
            return false;
        }
        let k = self.rng.below(3 * c.count);
        let at = c.at + (k / 3) * c.stride + (k % 3) * c.size;
        let v = *self.rng.pick(&[f64::NAN, f64::INFINITY, f64::NEG_INFINITY]);
        let bytes = match (c.size, c.big_endian) {
            (4, true) => (v as f32).to_be_bytes().to_vec(),
            (4, false) => (v as f32).to_le_bytes().to_vec(),
            (_, true) => v.to_be_bytes().to_vec(),
            (_, false) => v.to_le_bytes().to_vec(),
        };
        let edit = format!("coordinate {} of point {} (byte {at}) = {v}", k % 3, k / 3);
        self.splice(at..at + c.size, &bytes, edit)
    }

    /// A `>` or `"` of the XML head removed.
    fn remove_quote_or_bracket(&mut self) -> bool {
        let head = &self.seed.bytes[..self.seed.hot.min(self.seed.bytes.len())];
        let marks: Vec<usize> =
            (0..head.len()).filter(|&i| matches!(head[i], b'>' | b'"')).collect();
        if marks.is_empty() {
            return false;
        }
        let at = *self.rng.pick(&marks);
        let edit = format!("{:?} at byte {at} removed", head[at] as char);
        self.splice(at..at + 1, b"", edit)
    }

    /// A VTU attribute's value replaced.
    fn attribute_edit(&mut self) -> bool {
        let seed = self.seed;
        if seed.attrs.is_empty() {
            return false;
        }
        let (key, r) = self.rng.pick(&seed.attrs);
        let old = self.text(r);
        let new = match old.parse::<i64>() {
            Ok(n) if self.rng.below(4) == 0 => n.saturating_add(1).to_string(),
            _ => self.rng.pick(vtu_values(key)).to_string(),
        };
        let edit = format!("{key}={old:?} at byte {} -> {new:?}", r.start);
        self.splice(r.clone(), new.as_bytes(), edit)
    }

    /// An attribute put first in the `<VTKFile>`, `<Piece>` or a `<DataArray>` tag.
    fn attribute_insert(&mut self) -> bool {
        let head = &self.seed.bytes[..self.seed.hot.min(self.seed.bytes.len())];
        let tags: Vec<usize> = [&b"<VTKFile"[..], b"<Piece", b"<DataArray"]
            .iter()
            .flat_map(|t| {
                let n = t.len();
                head.windows(n).enumerate().filter(move |(_, w)| w == t).map(move |(i, _)| i + n)
            })
            .collect();
        if tags.is_empty() {
            return false;
        }
        let at = *self.rng.pick(&tags);
        let (k, v) = *self.rng.pick(&VTU_INSERTS);
        let text = format!(" {k}=\"{v}\"");
        let edit = format!("{text:?} inserted at byte {at}");
        self.splice(at..at, text.as_bytes(), edit)
    }

    /// A position for a blind edit: half the time in the seed's header.
    fn position(&mut self) -> usize {
        let len = self.b.len();
        let hot = self.seed.hot.clamp(1, len);
        if self.rng.below(2) == 0 {
            self.rng.below(hot)
        } else {
            self.rng.below(len)
        }
    }

    /// One edit that knows nothing of the format.
    fn blind_edit(&mut self) {
        let len = self.b.len();
        if len == 0 {
            let fill: Vec<u8> = (0..1 + self.rng.below(16)).map(|_| self.rng.u64() as u8).collect();
            self.splice(0..0, &fill, format!("{} random bytes into the empty file", fill.len()));
            return;
        }
        match self.rng.below(8) {
            0 | 1 => {
                let (at, bit) = (self.position(), self.rng.below(8));
                self.b[at] ^= 1 << bit;
                self.edits.push(format!("bit {bit} of byte {at} flipped"));
            }
            2 => {
                let n = 2 + self.rng.below(7);
                let at: Vec<usize> = (0..n).map(|_| self.position()).collect();
                for &a in &at {
                    self.b[a] ^= 1 + self.rng.below(255) as u8;
                }
                self.edits.push(format!("bytes {at:?} scrambled"));
            }
            3 => {
                let at = self.position();
                let v = *self.rng.pick(&[0x00u8, 0xff, 0x7f, 0x80]);
                self.b[at] = v;
                self.edits.push(format!("byte {at} = {v:#04x}"));
            }
            4 => {
                let at = if self.rng.below(2) == 0 { self.position() } else { self.rng.below(len) };
                self.b.truncate(at);
                self.edits.push(format!("truncated to {at} bytes"));
            }
            5 => {
                let from = self.position();
                let n = 1 + self.rng.below((len - from).min(256));
                let to = self.rng.below(len + 1);
                let chunk = self.b[from..from + n].to_vec();
                self.splice(to..to, &chunk, format!("bytes {from}..{} copied to {to}", from + n));
            }
            6 => {
                let at = self.position();
                let fill: Vec<u8> =
                    (0..1 + self.rng.below(16)).map(|_| self.rng.u64() as u8).collect();
                self.splice(at..at, &fill, format!("{} random bytes inserted at {at}", fill.len()));
            }
            _ => {
                let from = self.position();
                let n = 1 + self.rng.below((len - from).min(64));
                self.splice(from..from + n, b"", format!("bytes {from}..{} removed", from + n));
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Seeds.

/// A valid input and what the format-aware edits need to know about it.
#[derive(Debug)]
struct Seed {
    /// The file name, passed to the parser (its errors must start with it).
    name: String,
    bytes: Vec<u8>,
    /// Relative frequency among the reader's seeds (large files cost more per mutant).
    weight: u32,
    /// Length of the header, where half of the blind edits land.
    hot: usize,
    /// Text lines, and number and word tokens within them.
    lines: Vec<Range<usize>>,
    numbers: Vec<Range<usize>>,
    words: Vec<Range<usize>>,
    /// `key="value"` attributes of an XML head: the key and the value's bytes.
    attrs: Vec<(String, Range<usize>)>,
    /// Binary count and size fields.
    fields: Vec<Field>,
    /// Where the point coordinates are stored in binary, if they are.
    coords: Option<Coords>,
    /// Base64 streams that start with an array header: (offset, header word bytes, label).
    base64: Vec<(usize, usize, String)>,
    /// Whether a reader may refuse this seed (a feature it may lack); it is then left out.
    optional: bool,
    /// Why the reader refuses it, if it does.
    refused: Option<String>,
}

#[derive(Debug)]
struct Field {
    at: usize,
    width: usize,
    big_endian: bool,
    label: String,
}

/// Binary coordinates: component c of point p is the `size`-byte float at `at + p·stride + c·size`.
#[derive(Debug)]
struct Coords {
    at: usize,
    stride: usize,
    size: usize,
    count: usize,
    big_endian: bool,
}

impl Seed {
    fn new(name: &str, bytes: Vec<u8>, weight: u32) -> Self {
        Seed {
            name: name.into(),
            hot: bytes.len(),
            bytes,
            weight,
            lines: Vec::new(),
            numbers: Vec::new(),
            words: Vec::new(),
            attrs: Vec::new(),
            fields: Vec::new(),
            coords: None,
            base64: Vec::new(),
            optional: false,
            refused: None,
        }
    }

    /// Finds the text lines (UTF-8 without control characters) in the first `upto` bytes, and
    /// their tokens.
    fn scan_text(&mut self, upto: usize) {
        let b = &self.bytes[..upto];
        let mut start = 0;
        while start < b.len() {
            let end = b[start..].iter().position(|&c| c == b'\n').map_or(b.len(), |p| start + p);
            let line = &b[start..end];
            let text = std::str::from_utf8(line).is_ok()
                && line.iter().all(|&c| c >= 0x20 || c == b'\t' || c == b'\r');
            if text && line.iter().any(|c| !c.is_ascii_whitespace()) {
                self.lines.push(start..end);
                let token =
                    |c: u8| c.is_ascii_alphanumeric() || matches!(c, b'.' | b'+' | b'-' | b'_');
                let mut i = start;
                while i < end {
                    if !token(b[i]) {
                        i += 1;
                        continue;
                    }
                    let j = b[i..end].iter().position(|&c| !token(c)).map_or(end, |p| i + p);
                    let t = std::str::from_utf8(&b[i..j]).unwrap_or("");
                    if t.parse::<f64>().is_ok() && t.bytes().any(|c| c.is_ascii_digit()) {
                        self.numbers.push(i..j);
                    } else {
                        self.words.push(i..j);
                    }
                    i = j;
                }
            }
            start = end + 1;
        }
    }
}

/// The seeds of `reader`'s mutants, each marked with why the reader refuses it, if it does; only
/// optional seeds may be refused (they then make no mutants).
fn seeds(reader: Reader) -> Vec<Seed> {
    let all = match reader {
        Reader::Bgeo => vec![
            bgeo_seed("hostile-small.bgeo", small_bgeo(), 6),
            bgeo_seed(
                "ParticleData_Fluid_1.bgeo",
                gunzip(include_bytes!(
                    "../../../data/splishsplash-drop-r0.025/bgeo/ParticleData_Fluid_1.bgeo"
                )),
                2,
            ),
            bgeo_seed(
                "dam_break_frame_23_24389_particles.bgeo",
                gunzip(include_bytes!(
                    "../../../data/splashsurf/dam_break_frame_23_24389_particles.bgeo"
                )),
                1,
            ),
        ],
        Reader::Vtk => vec![
            vtk_seed("hostile-ascii.vtk", ascii_vtk(), 5),
            vtk_seed("hostile-binary.vtk", binary_vtk(), 5),
            vtk_seed(
                "cube_8_particles.vtk",
                include_bytes!("../../../data/splashsurf/cube_8_particles.vtk").to_vec(),
                3,
            ),
            vtk_seed(
                "cube_2366_particles.vtk",
                include_bytes!("../../../data/splashsurf/cube_2366_particles.vtk").to_vec(),
                2,
            ),
            vtk_seed(
                "double_dam_break_frame_26_4732_particles.vtk",
                include_bytes!(
                    "../../../data/splashsurf/double_dam_break_frame_26_4732_particles.vtk"
                )
                .to_vec(),
                1,
            ),
            vtk_seed(
                "hilbert2_7954_particles.vtk",
                include_bytes!("../../../data/splashsurf/hilbert2_7954_particles.vtk").to_vec(),
                1,
            ),
        ],
        Reader::Vtu => vec![
            vtu_seed("hostile-ascii.vtu", ascii_vtu(), 3),
            vtu_seed("hostile-raw.vtu", appended_vtu(false, true), 3),
            vtu_seed("hostile-zlib.vtu", appended_vtu(true, false), 3),
            vtu_seed(
                "fluid_250_particles.vtu",
                include_bytes!("../../../data/splashsurf/fluid_250_particles.vtu").to_vec(),
                3,
            ),
            // Base64 arrays: optional, for readers that take them.
            base64_vtu_seed("hostile-base64.vtu", false, false),
            base64_vtu_seed("hostile-base64-zlib.vtu", true, false),
            base64_vtu_seed("hostile-base64-appended.vtu", false, true),
        ],
        Reader::Scene => {
            let mut v: Vec<Seed> = BUILTIN
                .iter()
                .map(|(name, src)| text_seed(&format!("{name}.toml"), src.as_bytes().to_vec(), 1))
                .collect();
            v.push(text_seed("hostile-files.toml", FILES_SCENE.as_bytes().to_vec(), 1));
            v
        }
    };
    all.into_iter()
        .map(|mut s| {
            s.refused = match reader.parse(&s.bytes, &s.name) {
                (Err(e), _) => Some(e),
                (_, Some(p)) => Some(format!("{}: {}", p.class, p.detail)),
                (Ok(()), None) => None,
            };
            if let (Some(why), false) = (&s.refused, s.optional) {
                panic!(
                    "seed {} of the {} reader is not read cleanly: {why}",
                    s.name,
                    reader.name()
                );
            }
            s
        })
        .collect()
}

fn gunzip(bytes: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    flate2::read::MultiGzDecoder::new(bytes).read_to_end(&mut out).expect("a gzipped seed");
    out
}

fn text_seed(name: &str, bytes: Vec<u8>, weight: u32) -> Seed {
    let mut s = Seed::new(name, bytes, weight);
    s.scan_text(s.bytes.len());
    s
}

/// A BGEO seed: its header words and attribute fields, and its point records.
fn bgeo_seed(name: &str, bytes: Vec<u8>, weight: u32) -> Seed {
    let mut s = Seed::new(name, bytes, weight);
    let b = &s.bytes;
    let be16 = |at: usize| usize::from(u16::from_be_bytes([b[at], b[at + 1]]));
    let be32 = |at: usize| i32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]]);
    let mut field = |at: usize, width: usize, label: String| {
        s.fields.push(Field { at, width, big_endian: true, label });
    };
    let header = [
        "version",
        "point count",
        "primitive count",
        "point group count",
        "primitive group count",
        "point attribute count",
        "vertex attribute count",
        "primitive attribute count",
        "detail attribute count",
    ];
    for (k, label) in header.iter().enumerate() {
        field(5 + 4 * k, 4, label.to_string());
    }
    let (points, attributes) = (be32(9) as usize, be32(25));
    let (mut at, mut width) = (41, 4);
    for _ in 0..attributes {
        let len = be16(at);
        let attr = String::from_utf8_lossy(&b[at + 2..at + 2 + len]).into_owned();
        field(at, 2, format!("'{attr}' name length"));
        at += 2 + len;
        let size = be16(at);
        field(at, 2, format!("'{attr}' size"));
        field(at + 2, 4, format!("'{attr}' type"));
        let ty = be32(at + 2);
        at += 6;
        match ty {
            0 | 1 | 5 => {
                if size > 0 {
                    field(at, 4, format!("'{attr}' default"));
                }
                at += 4 * size;
            }
            4 => {
                field(at, 4, format!("'{attr}' string count"));
                let strings = be32(at);
                at += 4;
                for k in 0..strings {
                    field(at, 2, format!("'{attr}' string {k} length"));
                    at += 2 + be16(at);
                }
            }
            _ => panic!("seed {name}: attribute '{attr}' of type {ty}"),
        }
        width += size;
    }
    s.hot = at + 64;
    s.coords = Some(Coords { at, stride: 4 * width, size: 4, count: points, big_endian: true });
    s
}

/// A legacy VTK seed: its text lines, and where BINARY coordinates are.
fn vtk_seed(name: &str, bytes: Vec<u8>, weight: u32) -> Seed {
    let mut s = text_seed(name, bytes, weight);
    let binary = s.lines.get(2).is_some_and(|r| s.bytes[r.clone()].trim_ascii() == b"BINARY");
    if binary {
        s.hot = 512;
        let points = s.lines.iter().find(|r| s.bytes[(*r).clone()].starts_with(b"POINTS "));
        if let Some(r) = points {
            let line = String::from_utf8_lossy(&s.bytes[r.clone()]).into_owned();
            let words: Vec<&str> = line.split_whitespace().collect();
            let count = words.get(1).and_then(|w| w.parse().ok()).expect("POINTS n");
            let size = if words.get(2) == Some(&"double") { 8 } else { 4 };
            let at = r.end + 1;
            s.coords = Some(Coords { at, stride: 3 * size, size, count, big_endian: true });
        }
    }
    s
}

/// A VTU seed: the text and the attributes of its XML head, its appended-data headers, and raw
/// appended coordinates.
fn vtu_seed(name: &str, bytes: Vec<u8>, weight: u32) -> Seed {
    let mut s = Seed::new(name, bytes, weight);
    let b = &s.bytes;
    let head_end = find(b, b"<AppendedData").unwrap_or(b.len());
    s.hot = head_end;
    // key="value" in the head.
    let mut i = 0;
    while let Some(q) = find(&b[i..head_end], b"=\"").map(|q| i + q) {
        let key_start = b[..q]
            .iter()
            .rposition(|c| !(c.is_ascii_alphanumeric() || *c == b'_'))
            .map_or(0, |p| p + 1);
        let v = q + 2;
        let v_end = b[v..head_end].iter().position(|&c| c == b'"').map_or(head_end, |e| v + e);
        s.attrs.push((String::from_utf8_lossy(&b[key_start..q]).into_owned(), v..v_end));
        i = (v_end + 1).min(head_end);
    }
    // The header of each raw appended array (offset="…" counts from just after the '_').
    let raw = find(&b[head_end..], b"encoding=\"raw\"").is_some();
    if let Some(u) = b[head_end..].iter().position(|&c| c == b'_').filter(|_| raw) {
        let base = head_end + u + 1;
        let head = &b[..head_end];
        let zlib = find(head, b"vtkZLibDataCompressor").is_some();
        let h = if find(head, b"header_type=\"UInt64\"").is_some() { 8 } else { 4 };
        let word = |at: usize| {
            let mut w = [0u8; 8];
            w[..h].copy_from_slice(&b[at..at + h]);
            u64::from_le_bytes(w) as usize
        };
        let mut name = String::new();
        for (key, r) in &s.attrs {
            let value = String::from_utf8_lossy(&b[r.clone()]).into_owned();
            if key == "Name" {
                name = value;
                continue;
            }
            let Some(at) =
                value.parse::<usize>().ok().filter(|_| key == "offset").map(|o| base + o)
            else {
                continue;
            };
            let mut field = |at: usize, what: String| {
                s.fields.push(Field { at, width: h, big_endian: false, label: what });
            };
            if zlib {
                field(at, format!("'{name}' block count"));
                field(at + h, format!("'{name}' block size"));
                field(at + 2 * h, format!("'{name}' last block size"));
                for k in 0..word(at) {
                    field(at + (3 + k) * h, format!("'{name}' compressed size {k}"));
                }
            } else {
                field(at, format!("'{name}' byte count"));
                if name == "Points" && s.coords.is_none() {
                    let size = if find(head, b"type=\"Float64\" Name=\"Points\"").is_some() {
                        8
                    } else {
                        4
                    };
                    let count = word(at) / (3 * size);
                    let at = at + h;
                    s.coords =
                        Some(Coords { at, stride: 3 * size, size, count, big_endian: false });
                }
            }
        }
    }
    s.scan_text(head_end);
    s
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// Four points of a unit tetrahedron's corners, their velocities and ids, for the hand-made seeds.
const POINTS: [[f32; 3]; 4] = [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]];

fn velocity(i: usize) -> [f64; 3] {
    [0.5 * i as f64, -1.0, 0.25]
}

/// A BGEO with an int (`id`), a vector (`v`), a float (`density`) and a string-index (`phase`)
/// attribute.
fn small_bgeo() -> Vec<u8> {
    let mut b = b"BgeoV".to_vec();
    let i32s = |b: &mut Vec<u8>, v: &[i32]| v.iter().for_each(|x| b.extend(x.to_be_bytes()));
    let attr = |b: &mut Vec<u8>, name: &str, size: u16, ty: i32| {
        b.extend((name.len() as u16).to_be_bytes());
        b.extend(name.as_bytes());
        b.extend(size.to_be_bytes());
        b.extend(ty.to_be_bytes());
    };
    i32s(&mut b, &[5, POINTS.len() as i32, 0, 0, 0, 4, 0, 0, 0]);
    attr(&mut b, "id", 1, 1);
    i32s(&mut b, &[-1]);
    attr(&mut b, "v", 3, 5);
    i32s(&mut b, &[0, 0, 0]);
    attr(&mut b, "density", 1, 0);
    b.extend(1000f32.to_be_bytes());
    attr(&mut b, "phase", 1, 4);
    i32s(&mut b, &[2]);
    for s in ["water", "air"] {
        b.extend((s.len() as u16).to_be_bytes());
        b.extend(s.as_bytes());
    }
    for (i, p) in POINTS.iter().enumerate() {
        for x in [p[0], p[1], p[2], 1.0] {
            b.extend(x.to_be_bytes());
        }
        i32s(&mut b, &[i as i32]);
        for x in velocity(i) {
            b.extend((x as f32).to_be_bytes());
        }
        b.extend(1000f32.to_be_bytes());
        i32s(&mut b, &[(i % 2) as i32]);
    }
    b.extend([0x00, 0xff]);
    b
}

/// An ASCII legacy VTK file with cells, point data of every kind the reader takes, and cell data.
fn ascii_vtk() -> Vec<u8> {
    let mut s = String::from(
        "# vtk DataFile Version 3.0\nhostile ascii\nASCII\nDATASET UNSTRUCTURED_GRID\n\
         POINTS 4 float\n",
    );
    for p in POINTS {
        let _ = writeln!(s, "{} {} {}", p[0], p[1], p[2]);
    }
    s += "CELLS 4 8\n1 0 1 1 1 2 1 3\nCELL_TYPES 4\n1 1 1 1\n\
          POINT_DATA 4\nVECTORS velocity double\n";
    for i in 0..4 {
        let v = velocity(i);
        let _ = writeln!(s, "{} {} {}", v[0], v[1], v[2]);
    }
    s += "SCALARS id int 1\nLOOKUP_TABLE default\n0 1 2 3\nFIELD FieldData 1\ndensity 1 4 float\n\
          1000 1000 1000 1000\nCELL_DATA 4\nSCALARS kind int 1\nLOOKUP_TABLE default\n1 1 1 1\n";
    s.into_bytes()
}

/// The same as [`ascii_vtk`], BINARY (big-endian).
fn binary_vtk() -> Vec<u8> {
    let mut b = b"# vtk DataFile Version 4.1\nhostile binary\nBINARY\nDATASET UNSTRUCTURED_GRID\n\
                  POINTS 4 float\n"
        .to_vec();
    POINTS.iter().flatten().for_each(|x| b.extend(x.to_be_bytes()));
    b.extend(b"\nCELLS 4 8\n");
    (0..4).flat_map(|i| [1, i]).for_each(|x: i32| b.extend(x.to_be_bytes()));
    b.extend(b"\nCELL_TYPES 4\n");
    (0..4).for_each(|_| b.extend(1i32.to_be_bytes()));
    b.extend(b"\nPOINT_DATA 4\nVECTORS velocity double\n");
    (0..4).flat_map(velocity).for_each(|x| b.extend(x.to_be_bytes()));
    b.extend(b"\nSCALARS id int 1\nLOOKUP_TABLE default\n");
    (0..4).for_each(|i: i32| b.extend(i.to_be_bytes()));
    b.extend(b"\nFIELD FieldData 1\ndensity 1 4 float\n");
    (0..4).for_each(|_| b.extend(1000f32.to_be_bytes()));
    b.extend(b"\n");
    b
}

/// A VTU with ascii arrays.
fn ascii_vtu() -> Vec<u8> {
    let coords: Vec<String> = POINTS.iter().flatten().map(|x| x.to_string()).collect();
    let vel: Vec<String> = (0..4).flat_map(velocity).map(|x| x.to_string()).collect();
    format!(
        r#"<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian">
  <UnstructuredGrid>
    <Piece NumberOfPoints="4" NumberOfCells="0">
      <Points>
        <DataArray type="Float32" Name="Points" NumberOfComponents="3" format="ascii">{}</DataArray>
      </Points>
      <PointData>
        <DataArray type="Float64" Name="velocity" NumberOfComponents="3" format="ascii">{}</DataArray>
        <DataArray type="Int32" Name="index" format="ascii">0 1 2 3</DataArray>
      </PointData>
    </Piece>
  </UnstructuredGrid>
</VTKFile>
"#,
        coords.join(" "),
        vel.join(" ")
    )
    .into_bytes()
}

/// The arrays of the hand-made binary VTUs: (type, name, components, little-endian bytes).
fn vtu_arrays() -> [(&'static str, &'static str, usize, Vec<u8>); 3] {
    [
        ("Float32", "Points", 3, POINTS.iter().flatten().flat_map(|x| x.to_le_bytes()).collect()),
        ("Float64", "velocity", 3, (0..4).flat_map(velocity).flat_map(f64::to_le_bytes).collect()),
        ("Int64", "index", 1, (0..4i64).flat_map(i64::to_le_bytes).collect()),
    ]
}

/// A VTU with appended raw data, uncompressed or zlib (one block per array).
fn appended_vtu(zlib: bool, header64: bool) -> Vec<u8> {
    let arrays = vtu_arrays();
    let word = |n: usize| -> Vec<u8> {
        if header64 {
            (n as u64).to_le_bytes().to_vec()
        } else {
            (n as u32).to_le_bytes().to_vec()
        }
    };
    let mut blob = Vec::new();
    let mut tags = Vec::new();
    for (ty, name, comps, raw) in &arrays {
        let tag = format!(r#"<DataArray type="{ty}" Name="{name}" NumberOfComponents="{comps}""#);
        tags.push(format!(r#"{tag} format="appended" offset="{}"/>"#, blob.len()));
        if zlib {
            let packed = zlib_compress(raw);
            for n in [1, raw.len(), raw.len(), packed.len()] {
                blob.extend(word(n));
            }
            blob.extend(packed);
        } else {
            blob.extend(word(raw.len()));
            blob.extend(raw);
        }
    }
    let mut b = format!(
        r#"<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="{}"{}>
  <UnstructuredGrid>
    <Piece NumberOfPoints="4" NumberOfCells="0">
      <Points>
        {}
      </Points>
      <PointData>
        {}
        {}
      </PointData>
    </Piece>
  </UnstructuredGrid>
  <AppendedData encoding="raw">
   _"#,
        if header64 { "UInt64" } else { "UInt32" },
        if zlib { r#" compressor="vtkZLibDataCompressor""# } else { "" },
        tags[0],
        tags[1],
        tags[2]
    )
    .into_bytes();
    b.extend(blob);
    b.extend(b"\n  </AppendedData>\n</VTKFile>\n");
    b
}

/// A VTU whose arrays are base64: inline (`format="binary"`) or appended
/// (`<AppendedData encoding="base64">`), uncompressed (header and data encoded as one stream,
/// UInt32 header) or zlib (UInt64 header, encoded apart from the blocks), as VTK and meshio write
/// them.
/// Optional: a reader without base64 refuses it.
fn base64_vtu_seed(name: &str, zlib: bool, appended: bool) -> Seed {
    let h = if zlib { 8 } else { 4 };
    let word = |n: usize| (n as u64).to_le_bytes()[..h].to_vec();
    let mut texts = Vec::new();
    for (_, _, _, raw) in vtu_arrays() {
        texts.push(if zlib {
            let packed = zlib_compress(&raw);
            let header: Vec<u8> =
                [1, raw.len(), raw.len(), packed.len()].into_iter().flat_map(word).collect();
            base64_encode(&header) + &base64_encode(&packed)
        } else {
            base64_encode(&[word(raw.len()), raw].concat())
        });
    }
    let mut offset = 0;
    let tags: Vec<String> = vtu_arrays()
        .iter()
        .zip(&texts)
        .map(|((ty, name, comps, _), text)| {
            let head =
                format!(r#"<DataArray type="{ty}" Name="{name}" NumberOfComponents="{comps}""#);
            if appended {
                offset += text.len();
                format!(r#"{head} format="appended" offset="{}"/>"#, offset - text.len())
            } else {
                format!("{head} format=\"binary\">\n{text}\n</DataArray>")
            }
        })
        .collect();
    let tail = if appended {
        format!("  <AppendedData encoding=\"base64\">\n   _{}\n  </AppendedData>\n", texts.concat())
    } else {
        String::new()
    };
    let src = format!(
        r#"<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="{}"{}>
  <UnstructuredGrid>
    <Piece NumberOfPoints="4" NumberOfCells="0">
      <Points>
        {}
      </Points>
      <PointData>
        {}
        {}
      </PointData>
    </Piece>
  </UnstructuredGrid>
{tail}</VTKFile>
"#,
        if zlib { "UInt64" } else { "UInt32" },
        if zlib { r#" compressor="vtkZLibDataCompressor""# } else { "" },
        tags[0],
        tags[1],
        tags[2]
    );
    let mut s = vtu_seed(name, src.into_bytes(), 2);
    s.optional = true;
    for ((_, array, _, _), text) in vtu_arrays().iter().zip(&texts) {
        let at = find(&s.bytes, text.as_bytes()).expect("the array's base64 is in the file");
        let what = if zlib { "block count" } else { "byte count" };
        s.base64.push((at, h, format!("'{array}' {what}")));
    }
    s
}

const BASE64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Standard base64, padded.
fn base64_encode(data: &[u8]) -> String {
    let mut s = String::with_capacity(data.len().div_ceil(3) * 4);
    for c in data.chunks(3) {
        let n = c.iter().enumerate().fold(0u32, |n, (k, &b)| n | u32::from(b) << (16 - 8 * k));
        for k in 0..4 {
            s.push(if k <= c.len() {
                BASE64[(n >> (18 - 6 * k)) as usize & 63] as char
            } else {
                '='
            });
        }
    }
    s
}

/// Unpadded base64 (whole groups of 4 characters) decoded; None if a character is not base64.
fn base64_decode(text: &[u8]) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(text.len() / 4 * 3);
    for q in text.chunks_exact(4) {
        let mut n = 0u32;
        for &c in q {
            n = n << 6 | BASE64.iter().position(|&b| b == c)? as u32;
        }
        out.extend([(n >> 16) as u8, (n >> 8) as u8, n as u8]);
    }
    Some(out)
}

fn zlib_compress(raw: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(raw).expect("compress in memory");
    e.finish().expect("compress in memory")
}

/// A scene over particle files (no built-in scene has a `[files]` source).
const FILES_SCENE: &str = r#"name = "frames"
description = "SPlisHSPlasH output"
dt = 0.01
seed = 3
lookup = "inverted-hash"

[field]
h_a = 0.05
s_a = 1.5625e-5
iso = 0.5

[surface]
count = 1024
spacing = 0.01
settle = 0.2

[files]
paths = ["frame_0001.vtk", "frame_0002.vtk", "frame_0003.vtk"]
fps = 30.0
"#;
