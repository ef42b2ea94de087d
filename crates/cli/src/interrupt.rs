//! Ctrl-C (SIGINT; SIGTERM and SIGHUP too, `ctrlc`'s `termination` feature): an interrupted command
//! removes the temporary files it was writing (`NAME.XXXXXX.part` beside each output, see
//! `triaid_eval::output`) and exits with status 130, so that nothing half-written is left;
//! a live serial stream instead stops at its next read and reports its counts, and a second
//! Ctrl-C exits at once.

use std::sync::atomic::{AtomicBool, Ordering};

/// Whether the first Ctrl-C only asks the running loop to stop (a live stream).
static GRACEFUL: AtomicBool = AtomicBool::new(false);
/// Whether a stop was asked.
static STOP: AtomicBool = AtomicBool::new(false);

/// Installs the handler (once, at start-up). A failure leaves the default behaviour (the
/// process ends, the temporary files stay) and is not an error of the command.
pub fn install() {
    let _ = ctrlc::set_handler(|| {
        if GRACEFUL.load(Ordering::SeqCst) && !STOP.swap(true, Ordering::SeqCst) {
            return;
        }
        let removed = triaid_eval::output::remove_partial_files();
        let names: Vec<String> = removed.iter().map(|p| p.display().to_string()).collect();
        if names.is_empty() {
            eprintln!("triaid: interrupted");
        } else {
            eprintln!(
                "triaid: interrupted; removed the partial output {}",
                names.join(", ")
            );
        }
        std::process::exit(130);
    });
}

/// From now on the first Ctrl-C asks [`stop_requested`] to say true instead of exiting.
#[cfg_attr(not(feature = "serial"), allow(dead_code))]
pub fn stop_gracefully() {
    GRACEFUL.store(true, Ordering::SeqCst);
}

/// Whether Ctrl-C asked the running loop to stop.
#[cfg_attr(not(feature = "serial"), allow(dead_code))]
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}
