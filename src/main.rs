//! The `spinoff` command line.

mod cli;

fn main() {
    quiet_vulkan_layers();
    let args = <cli::Args as clap::Parser>::parse();
    if let Err(e) = cli::run(args) {
        eprintln!("spinoff: error: {e}");
        std::process::exit(e.exit_code());
    }
}

/// Mesa's implicit Vulkan layer `VK_LAYER_MESA_device_select` connects to a
/// Wayland display while the loader enumerates GPUs, and libwayland prints
/// `error: XDG_RUNTIME_DIR is invalid or not set in the environment.` on
/// every headless machine — on runs that then succeed, even on the cpu
/// backend (`--backend auto` probes for a GPU). spinoff ranks adapters
/// itself, so the layer has nothing to add: it is switched off through its
/// documented variable `NODEVICE_SELECT=1`, unless the user set that
/// variable. (`WGPU_ADAPTER_NAME` still picks an adapter.)
fn quiet_vulkan_layers() {
    if std::env::var_os("NODEVICE_SELECT").is_none() {
        // SAFETY: this is the first statement of `main`, before any other
        // thread exists (rayon's pool, wgpu's and the progress bars' threads
        // all start later), so nothing reads the environment concurrently.
        unsafe { std::env::set_var("NODEVICE_SELECT", "1") };
    }
}
