//! Progress bars for long jobs, one look for every command of both crates:
//! `label [bar] pos/len unit elapsed (eta ...)`.

use indicatif::{ProgressBar, ProgressStyle};

/// A bar of `len` units (0 when the job sets its length later) labelled `label`, counting `unit`,
/// with the elapsed time and an estimate of the time left.
pub fn progress_bar(label: &str, unit: &str, len: u64) -> ProgressBar {
    styled(len, &format!("{} {{bar:30}} {{pos}}/{{len}} {unit} {{elapsed}} (eta {{eta}})", escaped(label)))
}

/// A bar of `len` units labelled `label`, counting `unit` with their rate per second, and the job's
/// latest message after it (a training run's losses).
pub fn rate_bar(label: &str, unit: &str, len: u64) -> ProgressBar {
    styled(len, &format!("{} {{bar:30}} {{pos}}/{{len}} {unit} {{per_sec}} {{msg}}", escaped(label)))
}

/// A counter of bytes labelled `label`, for weights being loaded.
pub fn bytes_counter(label: &str) -> ProgressBar {
    styled(0, &format!("{} {{bytes}}", escaped(label)))
}

/// A spinner ticking on its own with `message`, for a step that reports no count (e.g. training a
/// classifier and scoring trajectories in one call).
pub fn spinner(message: &str) -> ProgressBar {
    let bar = ProgressBar::new_spinner().with_message(message.to_string());
    bar.enable_steady_tick(std::time::Duration::from_millis(250));
    bar
}

/// `label` with its braces doubled, so that it reads literally inside a template.
fn escaped(label: &str) -> String {
    label.replace('{', "{{").replace('}', "}}")
}

fn styled(len: u64, template: &str) -> ProgressBar {
    // Every template is built above from fixed parts and an escaped label, so it always parses;
    // the default bar is only a guard that keeps a job running.
    let style = ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar());
    ProgressBar::new(len).with_style(style)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_read_literally_and_bars_keep_their_length() {
        for label in ["sampling", "odd {label}", "}{", "rollout push random"] {
            assert_eq!(progress_bar(label, "steps", 7).length(), Some(7));
            assert_eq!(rate_bar(label, "frames", 9).length(), Some(9));
            assert_eq!(bytes_counter(label).length(), Some(0));
            let template = format!("{} {{bar:30}}", escaped(label));
            assert!(ProgressStyle::with_template(&template).is_ok(), "{template}");
        }
    }
}
