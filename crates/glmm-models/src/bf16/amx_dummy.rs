//! The AMX stub without the `amx` feature or off x86-64 Linux: AMX is never usable, so nothing
//! is ever packed for it.

pub(super) fn usable() -> bool {
    false
}

pub(super) fn to_bf16(_src: &[f32], _dst: &mut [u16], _relu: bool) {
    unreachable!("AMX weights are never packed without the amx kernel")
}

// The same variants as the kernel's `Out`, which `bf16/mod.rs` builds; nothing reads them here.
#[allow(dead_code)]
pub(super) enum Out<'a> {
    F32(&'a mut [f32]),
    Bf16 { dst: &'a mut [u16], relu: bool },
}

pub(super) fn gemm(
    _w: &[u16],
    _k_pad: usize,
    _n_pad: usize,
    _a: &[u16],
    _rows_pad: usize,
    _bias: &[f32],
    _out: Out<'_>,
) {
    unreachable!("AMX weights are never packed without the amx kernel")
}
