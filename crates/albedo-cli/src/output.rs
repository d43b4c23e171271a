//! Printing: errors and warnings to stderr, results to stdout.

use std::path::Path;

pub fn print_error(e: &anyhow::Error) {
    let mut msg = format!("error: {e}");
    for cause in e.chain().skip(1) {
        msg += &format!(": {cause}");
    }
    eprintln!("{msg}");
}

pub fn warn(msg: &str) {
    eprintln!("warning: {msg}");
}

/// A spinner on stderr while a large file is read (hidden when not a terminal).
pub fn reading_spinner(path: &Path) -> Option<indicatif::ProgressBar> {
    const LARGE: u64 = 64 << 20;
    let big = std::fs::metadata(path)
        .map(|m| m.len() > LARGE)
        .unwrap_or(false);
    big.then(|| {
        let bar = indicatif::ProgressBar::new_spinner();
        bar.set_message(format!("reading {}", path.display()));
        bar.enable_steady_tick(std::time::Duration::from_millis(120));
        bar
    })
}

/// A JSON number, or null for NaN and infinities.
pub fn json_number(v: f64) -> serde_json::Value {
    serde_json::Number::from_f64(v).map_or(serde_json::Value::Null, serde_json::Value::Number)
}

/// Reads a cloud with a spinner, printing the reader's notes as warnings.
pub fn read_cloud(
    path: &Path,
    input: &crate::cli::InputArgs,
) -> anyhow::Result<albedo::io::ReadOutput> {
    let bar = reading_spinner(path);
    let read = albedo::io::read(path, &input.read_options());
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let read = read?;
    for n in &read.notes {
        eprintln!("note: {n}");
    }
    Ok(read)
}

/// Writes results to stdout; a closed pipe (`albedo info x | head`) is not an error.
pub fn print_stdout(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}

/// `dir/calibration.toml` + "attenuation" → `dir/calibration_attenuation.png`.
pub fn beside(output: &Path, what: &str) -> std::path::PathBuf {
    let stem = output
        .file_stem()
        .map_or("albedo".into(), |s| s.to_string_lossy().into_owned());
    output.with_file_name(format!("{stem}_{what}.png"))
}

/// Writes the cloud (atomically, by the library), warning about every
/// field the target format cannot hold.
pub fn write_cloud(
    path: &Path,
    cloud: &albedo::PointCloud,
    output: &crate::cli::OutputArgs,
) -> anyhow::Result<()> {
    let lost = albedo::io::write(path, cloud, &output.write_options())?;
    for l in &lost {
        warn(&format!("{}: the target cannot hold {l}", path.display()));
    }
    Ok(())
}
