//! Opt-in phase timings, for performance work: with the environment
//! variable `ALBEDO_TIMINGS` set, each [`mark`] prints to stderr the wall
//! time since the first mark and (on Linux) the CPU time the process has
//! used so far, so that a phase's wall and CPU time can be read off the
//! differences: a phase whose CPU time grows no faster than its wall time
//! ran on one core. On Linux each mark also prints the resident memory
//! now and at its peak so far (VmRSS, VmHWM), so that a phase's memory can
//! be read off the same way.

use std::sync::OnceLock;
use std::time::Instant;

fn enabled() -> bool {
    static ON: OnceLock<bool> = OnceLock::new();
    *ON.get_or_init(|| std::env::var_os("ALBEDO_TIMINGS").is_some_and(|v| !v.is_empty()))
}

/// Prints `label` with the wall and CPU seconds so far, when enabled.
pub fn mark(label: &str) {
    if !enabled() {
        return;
    }
    static START: OnceLock<Instant> = OnceLock::new();
    let wall = START.get_or_init(Instant::now).elapsed().as_secs_f64();
    let cpu = cpu_seconds().map_or(String::new(), |c| format!("  cpu {c:7.2} s"));
    let memory = resident_mib().map_or(String::new(), |(now, peak)| {
        format!("  rss {now:6.0} MiB  peak {peak:6.0} MiB")
    });
    eprintln!("timing {label:<12} wall {wall:7.3} s{cpu}{memory}");
}

/// Resident memory now and at its peak (MiB), from /proc/self/status.
fn resident_mib() -> Option<(f64, f64)> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kib = |key: &str| -> Option<f64> {
        let line = status.lines().find(|l| l.starts_with(key))?;
        line.split_whitespace().nth(1)?.parse::<f64>().ok()
    };
    Some((kib("VmRSS:")? / 1024.0, kib("VmHWM:")? / 1024.0))
}

/// User + system time of this process (from /proc/self/stat, in clock ticks
/// of 1/100 s).
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name, which is in parentheses and may hold spaces.
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i)?.parse::<f64>().ok();
    Some((ticks(11)? + ticks(12)?) / 100.0)
}

#[cfg(test)]
mod tests {
    #[test]
    #[cfg(target_os = "linux")]
    fn cpu_time_is_read_and_grows() {
        let a = super::cpu_seconds().expect("/proc/self/stat");
        // Burn CPU until the clock (10 ms ticks) moves by 0.05 s: by the
        // work done, not the wall time, which on a loaded machine buys
        // less CPU (100 ms of wall had given 40 ms). Up to 20 s of wall.
        let t = std::time::Instant::now();
        let mut x = 0u64;
        let mut b = a;
        while b < a + 0.05 && t.elapsed().as_secs() < 20 {
            for _ in 0..1_000_000 {
                x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
            }
            std::hint::black_box(x);
            b = super::cpu_seconds().expect("/proc/self/stat");
        }
        assert!(b >= a + 0.05, "cpu {a} -> {b}");
    }
}
