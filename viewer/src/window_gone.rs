//! A window destroyed by another X client (`xdotool windowclose`, a window
//! manager's "destroy"): winit 0.30 then unwraps the BadWindow (or
//! BadDrawable) error of its next position or size query (x11/window.rs,
//! `inner_position_physical`, `inner_size_physical`) and
//! panics inside eframe's event loop, which would abort the viewer with a
//! backtrace. [`exit_when_destroyed`] turns exactly that panic into a clean
//! exit that says what happened; every other panic goes on as before.

/// Whether a panic at `file` saying `message` is winit's on a window that
/// no longer exists.
fn is_destroyed_window(file: &str, message: &str) -> bool {
    let gone = ["error_kind: Window", "error_kind: Drawable"];
    file.contains("winit")
        && file.ends_with("x11/window.rs")
        && gone.iter().any(|kind| message.contains(kind))
}

/// Installs the panic hook: on winit's destroyed-window panic, `before`
/// runs (ending the job `--open` started) and the viewer exits with status
/// 1 and one line; any other panic goes to the hook installed before.
pub fn exit_when_destroyed(before: impl Fn() + Send + Sync + 'static) {
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let file = info.location().map_or("", |at| at.file());
        let payload = info.payload();
        let message = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if !is_destroyed_window(file, message) {
            return previous(info);
        }
        eprintln!("viewer: the window was destroyed by another program (X11 BadWindow); closing");
        before();
        std::process::exit(1);
    }));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_winits_bad_window_panic_is_taken_for_a_destroyed_window() {
        let winit = "/root/.cargo/registry/src/index.crates.io-1949cf8c6b5b557f/winit-0.30.13/src/platform_impl/linux/x11/window.rs";
        let bad_window = "called `Result::unwrap()` on an `Err` value: X11(X11Error { error_kind: Window, error_code: 3, sequence: 498, bad_value: 4194307, minor_opcode: 0, major_opcode: 40, extension_name: None, request_name: Some(\"TranslateCoordinates\") })";
        assert!(is_destroyed_window(winit, bad_window));
        let bad_drawable = bad_window
            .replace(
                "error_kind: Window, error_code: 3",
                "error_kind: Drawable, error_code: 9",
            )
            .replace("TranslateCoordinates", "GetGeometry");
        assert!(is_destroyed_window(winit, &bad_drawable));
        // Another X error, or the same words from our own code, are panics.
        let bad_match = bad_window.replace("error_kind: Window", "error_kind: Match");
        assert!(!is_destroyed_window(winit, &bad_match));
        assert!(!is_destroyed_window("viewer/src/app.rs", bad_window));
        assert!(!is_destroyed_window(winit, "index out of bounds"));
    }
}
