//! naga validates every shader in `shaders/`, and the `Params` uniform that
//! every shader declares has one layout, the host's.

use std::path::Path;

fn shaders() -> Vec<(String, naga::Module)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut out = Vec::new();
    for entry in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
        let path = entry.expect("directory entry").path();
        if path.extension().and_then(|e| e.to_str()) != Some("wgsl") {
            continue;
        }
        let text = std::fs::read_to_string(&path).expect("readable shader");
        let module = naga::front::wgsl::parse_str(&text)
            .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&text)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&text)));
        out.push((
            path.file_name().unwrap().to_string_lossy().into_owned(),
            module,
        ));
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

#[test]
fn every_shader_validates() {
    let found = shaders();
    assert!(
        found.len() >= 2,
        "expected the GPU shaders in shaders/, found {:?}",
        found.iter().map(|s| &s.0).collect::<Vec<_>>()
    );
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
    #[cfg(feature = "gpu")]
    assert_eq!(
        layouts[0].1.1 as usize,
        spinoff::gpu::PARAMS_SIZE,
        "host Params size"
    );
}
