//! naga validates every shader the host compiles (`shaders/common.wgsl`
//! prepended to each pass), and the `Params` uniform they share has the
//! host's layout.

use std::path::Path;

/// The shader sources the host compiles (the shared declarations prepended
/// to each pass file), parsed and validated by naga.
fn shaders() -> Vec<(String, naga::Module)> {
    let mut out = Vec::new();
    for (name, text) in [
        ("prep.wgsl", spinoff::backend::gpu::PREP_WGSL),
        ("stencil.wgsl", spinoff::backend::gpu::STENCIL_WGSL),
    ] {
        let module = naga::front::wgsl::parse_str(text)
            .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(text)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(text)));
        out.push((name.to_string(), module));
    }
    out
}

#[test]
fn every_shader_validates() {
    // Every file in shaders/ is one the host compiles: the two passes and
    // the declarations they share (a stray file would be untested).
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| {
            e.expect("directory entry")
                .file_name()
                .to_string_lossy()
                .into_owned()
        })
        .filter(|n| n.ends_with(".wgsl"))
        .collect();
    files.sort();
    assert_eq!(files, ["common.wgsl", "prep.wgsl", "stencil.wgsl"]);
    let common = std::fs::read_to_string(dir.join("common.wgsl")).unwrap();
    for (name, text) in [
        ("prep.wgsl", spinoff::backend::gpu::PREP_WGSL),
        ("stencil.wgsl", spinoff::backend::gpu::STENCIL_WGSL),
    ] {
        let pass = std::fs::read_to_string(dir.join(name)).unwrap();
        assert_eq!(text, format!("{common}{pass}"), "{name} as compiled");
    }
    assert_eq!(shaders().len(), 2);
}

/// Members (name, offset) and size of the struct `name` in `module`.
fn struct_layout(module: &naga::Module, name: &str) -> (Vec<(String, u32)>, u32) {
    for (_, ty) in module.types.iter() {
        if ty.name.as_deref() == Some(name)
            && let naga::TypeInner::Struct { members, span } = &ty.inner
        {
            let members = members
                .iter()
                .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                .collect();
            return (members, *span);
        }
    }
    panic!("struct {name} not found");
}

#[test]
fn params_layout_is_shared() {
    let found = shaders();
    let layouts: Vec<_> = found
        .iter()
        .map(|(n, m)| (n, struct_layout(m, "Params")))
        .collect();
    for (name, layout) in &layouts[1..] {
        assert_eq!(
            layout, &layouts[0].1,
            "Params in {name} differs from {}",
            layouts[0].0
        );
    }
    // The read-back record the host casts the `partials` buffer to.
    let (_, partial_size) = struct_layout(&found[1].1, "Partial");
    #[cfg(feature = "gpu")]
    assert_eq!(
        partial_size as usize,
        spinoff::backend::gpu::PARTIAL_SIZE,
        "host Partial size"
    );
    #[cfg(feature = "gpu")]
    assert_eq!(
        layouts[0].1.1 as usize,
        spinoff::backend::gpu::PARAMS_SIZE,
        "host Params size"
    );
}
