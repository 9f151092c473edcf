//! The firmware under QEMU against the host (scripts/test runs it after building the
//! firmware): runs `qemu.sh` on the release ELF (QEMU's mps2-an386, a Cortex-M4F, with
//! `-icount shift=0`), then checks
//!
//! - that the firmware is the one built from these sources (the generated code's fingerprint);
//! - `y` of every step against the host's `y` for the same states in the same scalar (f32):
//!   the largest component difference at most `F32_TOLERANCE` of `‖y‖∞`; and reports its
//!   deviation from the host's f64 `y` (the cost of single precision);
//! - the instructions of one controller step (SysTick ticks, calibrated in instructions by a
//!   loop of known length): the plain step's median at most `MEDIAN_BOUND` and its maximum
//!   at most `MAX_BOUND`, the coordinated step's maximum at most `COORDINATED_MAX_BOUND`;
//! - flash (text + rodata + data), RAM (data + bss) and the stack's high-water marks, against
//!   regression bounds.
//!
//! Every figure is printed (`cargo test -- --nocapture` shows them). Set `TPIK_FIRMWARE_ELF`
//! to test another build.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use tpik_firmware::{PASSES, Pass, states, trident};

/// `max |y_fw − y_host| ≤ F32_TOLERANCE · max(‖y_host‖∞, Y_FLOOR)` for the f32 firmware
/// against the f32 host: both IEEE single precision, they differ only where the math library
/// does (the firmware's sqrtf/hypotf/sinf/cosf are its own, libm-m4f, within an ulp).
const F32_TOLERANCE: f64 = 1e-5;
/// The same against the f64 host: what single precision costs, with a wide margin.
const F64_TOLERANCE: f64 = 1e-3;
/// `y` smaller than this is compared absolutely (rad/s, m/s).
const Y_FLOOR: f64 = 1e-3;

/// The target of the firmware issue: one TRIDENT controller step in at most 250 000
/// instructions. The median of the plain step meets it; the steps whose eigen-decompositions
/// iterate longest do not (docs/src/deployment.md, "Firmware"), so their bound is a regression bound, about
/// 10 % above what they take (293 k).
const MEDIAN_BOUND: u64 = 250_000;
const MAX_BOUND: u64 = 320_000;
/// The step with the arm-vehicle coordination (two solves): a regression bound (419 k).
const COORDINATED_MAX_BOUND: u64 = 460_000;

/// Regression bounds on the memory (measured: flash 159 KiB; RAM 28.6 KiB, 22.8 KiB since
/// 2026-12-18 with the solver sized for the stack; 5.2 KiB of stack while stepping; while
/// building the controller 27.9 KiB by value, 4.6 KiB in place with `Controller::new_in`
/// since 2026-12-18, whose bound is issue 12's target).
const FLASH_BOUND: u64 = 192 * 1024;
const RAM_BOUND: u64 = 32 * 1024;
const CONSTRUCTION_STACK_BOUND: u64 = 8 * 1024;
const STEP_STACK_BOUND: u64 = 8 * 1024;

fn manifest() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn elf() -> PathBuf {
    std::env::var_os("TPIK_FIRMWARE_ELF").map_or_else(
        || manifest().join("target/thumbv7em-none-eabihf/release/tpik-firmware"),
        PathBuf::from,
    )
}

/// What the firmware printed.
struct Run {
    scalar: String,
    fingerprint: u64,
    ticks_per_million: u64,
    /// (pass, state) -> (ticks, y bits)
    steps: BTreeMap<(String, usize), (u64, Vec<u64>)>,
    stack: BTreeMap<String, u64>,
}

fn field<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    line.split_whitespace()
        .find_map(|w| w.strip_prefix(key)?.strip_prefix('='))
}

fn parse(out: &str) -> Run {
    let mut run = Run {
        scalar: String::new(),
        fingerprint: 0,
        ticks_per_million: 0,
        steps: BTreeMap::new(),
        stack: BTreeMap::new(),
    };
    let mut done = false;
    for line in out.lines() {
        if line.starts_with("tpik-firmware ") {
            run.scalar = field(line, "scalar").expect("scalar=").into();
            let f = field(line, "fingerprint").expect("fingerprint=");
            run.fingerprint = u64::from_str_radix(f.trim_start_matches("0x"), 16).unwrap();
        } else if line.starts_with("calibrate ") {
            assert_eq!(field(line, "instructions"), Some("1000000"));
            run.ticks_per_million = field(line, "ticks").unwrap().parse().unwrap();
        } else if let Some(rest) = line.strip_prefix("y ") {
            let mut w = rest.split_whitespace();
            let pass = w.next().unwrap().to_string();
            let k: usize = w.next().unwrap().parse().unwrap();
            let ticks: u64 = w
                .next()
                .and_then(|t| t.strip_prefix("ticks="))
                .expect("ticks=")
                .parse()
                .unwrap();
            let y: Vec<u64> = w.map(|h| u64::from_str_radix(h, 16).unwrap()).collect();
            run.steps.insert((pass, k), (ticks, y));
        } else if line.starts_with("stack ") {
            for w in line.split_whitespace().skip(1) {
                let (k, v) = w.split_once('=').unwrap();
                run.stack.insert(k.into(), v.parse().unwrap());
            }
        } else if line.starts_with("error") || line.starts_with("panic") {
            panic!("the firmware failed: {line}");
        } else if line == "done" {
            done = true;
        }
    }
    assert!(done, "the firmware did not finish; its output:\n{out}");
    run
}

/// Runs the firmware under QEMU (qemu.sh) and returns its output.
fn qemu() -> String {
    let elf = elf();
    assert!(
        elf.exists(),
        "no firmware at {}: build it first (in crates/tpik-firmware: \
         cargo build --release --target thumbv7em-none-eabihf)",
        elf.display()
    );
    let out = Command::new(manifest().join("qemu.sh"))
        .arg(&elf)
        .output()
        .unwrap_or_else(|e| panic!("running qemu.sh: {e}"));
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "QEMU failed ({}; qemu-system-arm installed? timeout 124 = QEMU_TIMEOUT):\n\
         stdout:\n{stdout}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// (name, size) of every section of an ELF32 little-endian file.
fn sections(path: &Path) -> Vec<(String, u64)> {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..5], b"\x7fELF\x01", "an ELF32 file");
    let u16_at = |o: usize| u64::from(u16::from_le_bytes([b[o], b[o + 1]]));
    let u32_at = |o: usize| u64::from(u32::from_le_bytes(b[o..o + 4].try_into().unwrap()));
    let (shoff, shentsize, shnum, shstrndx) = (
        u32_at(0x20) as usize,
        u16_at(0x2e) as usize,
        u16_at(0x30) as usize,
        u16_at(0x32) as usize,
    );
    let header = |i: usize| shoff + i * shentsize;
    let strtab = u32_at(header(shstrndx) + 0x10) as usize;
    (0..shnum)
        .map(|i| {
            let h = header(i);
            let name_at = strtab + u32_at(h) as usize;
            let end = b[name_at..].iter().position(|c| *c == 0).unwrap();
            let name = String::from_utf8_lossy(&b[name_at..name_at + end]).into_owned();
            (name, u32_at(h + 0x14))
        })
        .collect()
}

fn median(v: &mut [u64]) -> u64 {
    v.sort_unstable();
    v[v.len() / 2]
}

/// `max_i |a_i − b_i| / max(‖b‖∞, Y_FLOOR)`.
fn deviation(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(Y_FLOOR, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
        / scale
}

/// Distance in units in the last place between two f32.
fn ulps(a: f32, b: f32) -> u64 {
    let key = |x: f32| {
        let i = x.to_bits() as i32;
        if i < 0 {
            i64::from(i32::MIN) - i64::from(i)
        } else {
            i64::from(i)
        }
    };
    (key(a) - key(b)).unsigned_abs()
}

#[test]
fn firmware_under_qemu_matches_the_host() {
    let out = qemu();
    let run = parse(&out);
    assert_eq!(
        run.fingerprint,
        states::FINGERPRINT,
        "the firmware at {} was built from other sources (generated stack or states): \
         rebuild it (cargo build --release --target thumbv7em-none-eabihf)",
        elf().display()
    );
    assert_eq!(run.scalar, "f32", "CI checks the f32 firmware");
    let expected = PASSES.len() * states::STATES.len();
    assert_eq!(run.steps.len(), expected, "steps printed");

    // the host, same states, same order: f32 and f64
    let mut host32 = BTreeMap::new();
    tpik_firmware::run::<f32>(|p, k, y| {
        host32.insert(
            (p.name().to_string(), k),
            y.iter().copied().collect::<Vec<f32>>(),
        );
    })
    .unwrap();
    let mut host64 = BTreeMap::new();
    tpik_firmware::run::<f64>(|p, k, y| {
        host64.insert(
            (p.name().to_string(), k),
            y.iter().copied().collect::<Vec<f64>>(),
        );
    })
    .unwrap();

    // instructions per tick: QEMU's icount (1 ns per instruction) and the 25 MHz SysTick
    assert!(
        run.ticks_per_million > 0,
        "the calibration loop took no ticks"
    );
    let instructions = |ticks: u64| ticks * 1_000_000 / run.ticks_per_million;

    println!(
        "\nTRIDENT stack on {} (QEMU mps2-an386, Cortex-M4F), {} states x {} passes, {}",
        elf().display(),
        states::STATES.len(),
        PASSES.len(),
        run.scalar
    );
    println!(
        "calibration: 1 000 000 instructions = {} SysTick ticks ({} instructions a tick)",
        run.ticks_per_million,
        1_000_000 / run.ticks_per_million
    );
    println!(
        "{:>12} {:>5} {:>12} {:>9} {:>12} {:>12}",
        "pass", "state", "instructions", "max ulps", "dev. f32", "dev. f64"
    );
    let mut failures = Vec::new();
    let mut worst32: f64 = 0.0;
    let mut worst64: f64 = 0.0;
    let mut worst_ulps = 0;
    let mut identical = 0;
    let mut counts: BTreeMap<&str, Vec<u64>> = BTreeMap::new();
    for pass in PASSES {
        for k in 0..states::STATES.len() {
            let key = (pass.name().to_string(), k);
            let (ticks, bits) = &run.steps[&key];
            assert_eq!(bits.len(), trident::N, "{key:?}: components of y");
            let fw: Vec<f32> = bits.iter().map(|b| f32::from_bits(*b as u32)).collect();
            let h32 = &host32[&key];
            let h64 = &host64[&key];
            let fw64: Vec<f64> = fw.iter().map(|x| f64::from(*x)).collect();
            let h32_64: Vec<f64> = h32.iter().map(|x| f64::from(*x)).collect();
            let d32 = deviation(&fw64, &h32_64);
            let d64 = deviation(&fw64, h64);
            let u = fw.iter().zip(h32).map(|(a, b)| ulps(*a, *b)).max().unwrap();
            if fw.iter().zip(h32).all(|(a, b)| a.to_bits() == b.to_bits()) {
                identical += 1;
            }
            worst32 = worst32.max(d32);
            worst64 = worst64.max(d64);
            worst_ulps = worst_ulps.max(u);
            let n = instructions(*ticks);
            counts.entry(pass.name()).or_default().push(n);
            println!(
                "{:>12} {k:>5} {n:>12} {u:>9} {d32:>12.2e} {d64:>12.2e}",
                pass.name()
            );
            if !(d32 <= F32_TOLERANCE) {
                failures.push(format!(
                    "{} state {k}: firmware y deviates from the host's f32 y by {d32:.3e} of |y| \
                     (tolerance {F32_TOLERANCE:e})\n  firmware {fw:?}\n  host     {h32:?}",
                    pass.name()
                ));
            }
            if !(d64 <= F64_TOLERANCE) {
                failures.push(format!(
                    "{} state {k}: firmware y deviates from the host's f64 y by {d64:.3e} of |y| \
                     (tolerance {F64_TOLERANCE:e})\n  firmware {fw:?}\n  host     {h64:?}",
                    pass.name()
                ));
            }
        }
    }
    println!(
        "y against the host: {identical} of {expected} steps bit-identical to the host's f32; \
         largest deviation {worst32:.2e} of |y| ({worst_ulps} ulps) from the f32 host, \
         {worst64:.2e} from the f64 host"
    );
    for pass in PASSES {
        let v = counts.get_mut(pass.name()).unwrap();
        let (min, max) = (*v.iter().min().unwrap(), *v.iter().max().unwrap());
        let med = median(v);
        println!(
            "instructions per step, {}: median {med}, min {min}, max {max}",
            pass.name()
        );
        let (median_bound, max_bound) = match pass {
            Pass::Plain => (MEDIAN_BOUND, MAX_BOUND),
            Pass::Coordinated => (u64::MAX, COORDINATED_MAX_BOUND),
        };
        if med > median_bound {
            failures.push(format!(
                "{} step: median {med} instructions, above the bound of {median_bound}",
                pass.name()
            ));
        }
        if max > max_bound {
            failures.push(format!(
                "{} step: {max} instructions at most, above the regression bound of {max_bound}",
                pass.name()
            ));
        }
    }

    // memory
    let secs = sections(&elf());
    let size = |names: &[&str]| -> u64 {
        secs.iter()
            .filter(|(n, _)| names.contains(&n.as_str()))
            .map(|(_, s)| s)
            .sum()
    };
    let flash = size(&[".vector_table", ".text", ".rodata", ".data"]);
    let ram = size(&[".data", ".bss", ".uninit"]);
    let st = &run.stack;
    println!(
        "flash {flash} B (.text {}, .rodata {}, .vector_table {}, .data {}); \
         RAM {ram} B (.data {}, .bss {}: the controller {} B)",
        size(&[".text"]),
        size(&[".rodata"]),
        size(&[".vector_table"]),
        size(&[".data"]),
        size(&[".data"]),
        size(&[".bss"]),
        st["controller"]
    );
    let step_stack = st["steps"];
    println!(
        "stack high-water: {} B while building the controller, {step_stack} B while stepping \
         ({} B of it main's frame and the reset handler's, {} B the step's own)",
        st["construction"],
        st["main"],
        step_stack - st["main"]
    );
    for (what, got, bound) in [
        ("flash", flash, FLASH_BOUND),
        ("RAM (data + bss)", ram, RAM_BOUND),
        (
            "stack while building",
            st["construction"],
            CONSTRUCTION_STACK_BOUND,
        ),
        ("stack while stepping", step_stack, STEP_STACK_BOUND),
    ] {
        if got > bound {
            failures.push(format!(
                "{what}: {got} B, above the regression bound of {bound} B"
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "\n\nFIRMWARE CHECK FAILED:\n{}\n",
        failures.join("\n")
    );
}
