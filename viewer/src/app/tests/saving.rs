//! No silent overwrite: Save view to a file that exists asks first (the
//! file stays as it was until the user says Replace), a new name goes
//! beside the data the user opened and names them, not the job's
//! converted grid file, and a cache folder is refused.

use super::*;

/// A fresh folder for one test.
fn folder(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("sparsecast-app-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

impl Window {
    fn ctrl_s(&mut self) {
        self.harness
            .key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::S);
        self.settle();
    }
}

/// A hand-written scene opened with Ctrl+O, then Ctrl+S: the window asks;
/// Cancel keeps the file (its comments too), Replace writes the view.
#[test]
fn save_view_over_an_existing_file_asks_and_replaces_only_on_yes() {
    let (mut window, start) = context_window();
    let dir = folder("replace");
    let path = dir.join("hand-written.toml");
    let hand = "# my notes on this view: keep them\n[view]\nwidth = 64\nheight = 48\n";
    std::fs::write(&path, hand).unwrap();
    window.harness.state_mut().view_path = path.display().to_string();
    window
        .harness
        .key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::O);
    window.settle();
    let status = window.harness.state().status.clone();
    assert!(status.starts_with("opened view"), "{status}");
    // The path field still names it: Ctrl+S asks instead of replacing.
    window.ctrl_s();
    let status = window.harness.state().status.clone();
    assert!(status.contains("exists: replace it"), "{status}");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), hand);
    window
        .harness
        .get_by_label_contains("Replace it with this view?");
    window.harness.get_by_label("Cancel").click();
    window.settle();
    assert_eq!(std::fs::read_to_string(&path).unwrap(), hand, "cancelled");
    let status = window.harness.state().status.clone();
    assert!(status.starts_with("not saved"), "{status}");
    assert!(window.harness.query_by_label("Replace").is_none());
    // Asked again, and this time replaced.
    window.ctrl_s();
    assert_eq!(std::fs::read_to_string(&path).unwrap(), hand);
    window.harness.get_by_label("Replace").click();
    window.settle();
    assert_eq!(
        window.harness.state().status,
        format!("saved view {}", path.display())
    );
    let file = crate::view_file::read(&path).unwrap();
    assert_eq!(file.view.camera, Some(start.view.camera));
    assert_eq!(file.function.as_deref(), Some("blobs"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Under `viewer --open DATA` (the relay renders a converted grid file in
/// the cache): a new name goes beside DATA and names it, and the file
/// names DATA, not the cache file; Save PNG goes beside it too. A typed
/// path in a cache folder is refused.
#[test]
fn under_open_a_view_is_saved_beside_the_data_opened_and_names_it() {
    let (mut window, _) = context_window();
    let dir = folder("beside");
    let data = dir.join("my-head.nrrd");
    std::fs::write(&data, "NRRD0004\n").unwrap();
    let cached = std::path::PathBuf::from("/root/.cache/sparsecast/my-head-0123abcd.sgrid");
    {
        let app = window.harness.state_mut();
        app.opened = vec![data.clone()];
        let facts = app.dataset.as_mut().unwrap();
        facts.source = Some(protocol::scene_file::DataSource {
            dataset: Some(cached.clone()),
            ..Default::default()
        });
    }
    window.ctrl_s();
    let status = window.harness.state().status.clone();
    let saved = std::path::PathBuf::from(status.strip_prefix("saved view ").expect(&status));
    assert_eq!(saved.parent(), Some(dir.as_path()), "{status}");
    let name = saved.file_name().unwrap().to_string_lossy().into_owned();
    assert!(name.starts_with("sparsecast-my-head-"), "{name}");
    let text = std::fs::read_to_string(&saved).unwrap();
    assert!(text.contains("viewer --open"), "{text}");
    let file = crate::view_file::read(&saved).unwrap();
    assert_eq!(file.dataset.as_deref(), Some(data.as_path()));
    assert!(!text.contains("0123abcd"), "names the cache file: {text}");
    // Saved again (the field now names that file): asked, not replaced.
    window.ctrl_s();
    assert!(window.harness.state().replace.is_some());
    window.harness.get_by_label("Cancel").click();
    window.settle();
    assert_eq!(std::fs::read_to_string(&saved).unwrap(), text);
    // Save PNG: beside the data too.
    window.harness.get_by_label("Save PNG").click();
    window.settle();
    let status = window.harness.state().status.clone();
    let png = std::path::PathBuf::from(status.strip_prefix("saved ").expect(&status));
    assert_eq!(png.parent(), Some(dir.as_path()), "{status}");
    // A typed path in the cache folder: refused, nothing written.
    if let Some(home) = std::env::var_os("HOME") {
        let cache = std::path::PathBuf::from(home).join(".cache/sparsecast");
        let typed = cache.join(format!("view-{}.toml", std::process::id()));
        window.harness.state_mut().view_path = typed.display().to_string();
        window.ctrl_s();
        let status = window.harness.state().status.clone();
        assert!(status.contains("in the cache folder"), "{status}");
        assert!(!typed.exists());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
