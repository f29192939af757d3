//! The signals a long command stops on: SIGINT, SIGTERM and SIGHUP set one flag, which the
//! runs poll at each accepted step.

use std::sync::OnceLock;

use spacemanip_sim::Cancel;

/// The flag every long command's runs stop on; set by SIGINT, SIGTERM and SIGHUP.
pub(crate) fn cancel() -> &'static Cancel {
    static CANCEL: OnceLock<Cancel> = OnceLock::new();
    CANCEL.get_or_init(Cancel::new)
}

/// Installs the handler of SIGINT (Ctrl-C), SIGTERM (what `kill` and Slurm send at a job's
/// time limit) and SIGHUP (a closed terminal) once: each stops the runs at their next step,
/// and the command writes its consistent partial outputs and exits 1.
pub(crate) fn install_signal_handlers() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(|| cancel().cancel());
    });
}
