//! CPU time of a process or thread from Linux's `/proc` (what the benches and the lifecycle test
//! measure a node by): user + system seconds, NaN where the file cannot be read.

/// CPU seconds the process `pid` has used, from `/proc/<pid>/stat`.
pub fn process_cpu_seconds(pid: u32) -> f64 {
    stat_cpu_seconds(&format!("/proc/{pid}/stat"))
}

/// CPU seconds from a `stat` file of `/proc` (a process's or a thread's).
pub fn stat_cpu_seconds(path: &str) -> f64 {
    let stat = std::fs::read_to_string(path).unwrap_or_default();
    // Fields after the parenthesised command name: state is field 3, utime 14, stime 15.
    let after = stat.rsplit_once(')').map_or("", |(_, rest)| rest);
    let fields: Vec<&str> = after.split_whitespace().collect();
    let ticks = |i: usize| fields.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(f64::NAN);
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    (ticks(11) + ticks(12)) / hz
}

#[cfg(test)]
mod tests {
    #[test]
    fn this_process_has_used_some_cpu_and_a_missing_one_none() {
        let own = super::process_cpu_seconds(std::process::id());
        assert!(own.is_finite() && own >= 0.0, "{own}");
        assert!(super::stat_cpu_seconds("/proc/does-not-exist/stat").is_nan());
    }
}
