//! Opt-in phase timings, for performance work: with the environment
//! variable `ALBEDO_TIMINGS` set, each [`mark`] prints to stderr the wall
//! time since the first mark and (on Linux) the CPU time the process has
//! used so far, so that a phase's wall and CPU time can be read off the
//! differences: a phase whose CPU time grows no faster than its wall time
//! ran on one core.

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
    match cpu_seconds() {
        Some(cpu) => eprintln!("timing {label:<12} wall {wall:7.3} s  cpu {cpu:7.2} s"),
        None => eprintln!("timing {label:<12} wall {wall:7.3} s"),
    }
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
        // Burn ~0.1 s of CPU.
        let t = std::time::Instant::now();
        let mut x = 0u64;
        while t.elapsed().as_millis() < 100 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
        }
        std::hint::black_box(x);
        let b = super::cpu_seconds().expect("/proc/self/stat");
        assert!(b >= a + 0.05, "cpu {a} -> {b}");
    }
}
