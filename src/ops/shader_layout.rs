//! Test support: each kernel's binding-0 parameter struct as naga reads it from the WGSL, so the
//! Rust struct that fills it can be held against it field by field.

use wgpu::naga;

use crate::gpu::{Kernel, Precision, Reductions, Shader};

/// The parsed and validated module of `shader` at `precision`.
fn module(shader: Shader, precision: Precision) -> (naga::Module, naga::valid::ModuleInfo) {
    let source = shader.source(precision, Reductions::Workgroup);
    let module = naga::front::wgsl::parse_str(&source)
        .unwrap_or_else(|e| panic!("{}: {}", shader.file_name(), e.emit_to_string(&source)));
    let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&module)
        .unwrap_or_else(|e| panic!("{}: {e:?}", shader.file_name()));
    (module, info)
}

/// The type of the binding-0 global that `entry` of `module` uses.
fn params_type<'m>(module: &'m naga::Module, info: &naga::valid::ModuleInfo, entry: &str) -> &'m naga::TypeInner {
    let index =
        module.entry_points.iter().position(|ep| ep.name == entry).unwrap_or_else(|| panic!("no entry {entry}"));
    let uses = info.get_entry_point(index);
    let slot = Some(naga::ResourceBinding { group: 0, binding: 0 });
    let (_, var) = module
        .global_variables
        .iter()
        .find(|(handle, var)| var.binding == slot && !uses[*handle].is_empty())
        .unwrap_or_else(|| panic!("{entry} reads no binding 0"));
    &module.types[var.ty].inner
}

/// Asserts that `kernel`'s binding-0 struct is `size` bytes with exactly `fields` (name, byte
/// offset) in order: the Rust struct behind [`assert_params_mirror!`] lays out the same bytes.
pub(crate) fn assert_mirror(kernel: Kernel, size: usize, fields: &[(&str, usize)]) {
    let (module, info) = module(kernel.shader, kernel.precision);
    let naga::TypeInner::Struct { members, span } = params_type(&module, &info, kernel.entry) else {
        panic!("{}'s parameters are not a struct", kernel.entry);
    };
    let shader: Vec<(&str, usize)> =
        members.iter().map(|m| (m.name.as_deref().unwrap_or("?"), m.offset as usize)).collect();
    assert_eq!(shader, fields, "{}: WGSL fields and offsets against the Rust struct's", kernel.entry);
    assert_eq!(*span as usize, size, "{}: WGSL struct size against the Rust struct's", kernel.entry);
    assert_eq!(size % 4, 0, "{}: parameters are whole 32-bit words", kernel.entry);
}

/// Asserts that each kernel's binding-0 struct mirrors the Rust struct `$ty` with fields
/// `$field...` in order (names, offsets, size).
macro_rules! assert_params_mirror {
    ($ty:ty, [$($kernel:expr),+ $(,)?], [$($field:ident),+ $(,)?]) => {
        for kernel in [$($kernel),+] {
            $crate::ops::shader_layout::assert_mirror(
                kernel,
                std::mem::size_of::<$ty>(),
                &[$((stringify!($field), std::mem::offset_of!($ty, $field))),+],
            );
        }
    };
}
pub(crate) use assert_params_mirror;

#[test]
fn every_entry_point_reads_a_params_struct() {
    for shader in Shader::ALL {
        let (module, info) = module(shader, Precision::F16);
        for ep in &module.entry_points {
            let ty = params_type(&module, &info, &ep.name);
            assert!(
                matches!(ty, naga::TypeInner::Struct { .. }),
                "{}: {} binds no struct",
                shader.file_name(),
                ep.name
            );
        }
    }
}
