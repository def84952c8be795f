//! 64-byte aligned buffers for the AMX tile rows.

/// A zero-initialised buffer whose first element is 64-byte aligned (AMX tile rows are 64 bytes:
/// unaligned rows would straddle two cache lines). Its length is fixed at creation.
pub(super) struct Aligned64<T> {
    buf: Vec<T>,
    off: usize,
    len: usize,
}

impl<T: Copy + Default> Aligned64<T> {
    pub(super) fn zeroed(len: usize) -> Self {
        let pad = 64 / std::mem::size_of::<T>();
        let buf = vec![T::default(); len + pad];
        let off = buf.as_ptr().align_offset(64);
        assert!(off < pad, "cannot align the buffer");
        Self { buf, off, len }
    }

    /// Makes the length `len` (reallocating, zeroed, if it differs; otherwise keeping contents).
    pub(super) fn set_len(&mut self, len: usize) {
        if self.len != len {
            *self = Self::zeroed(len);
        }
    }
}

impl<T: Copy + Default> Default for Aligned64<T> {
    fn default() -> Self {
        Self::zeroed(0)
    }
}

impl<T> std::ops::Deref for Aligned64<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        &self.buf[self.off..self.off + self.len]
    }
}

impl<T> std::ops::DerefMut for Aligned64<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        &mut self.buf[self.off..self.off + self.len]
    }
}

impl<T: Copy + Default> Clone for Aligned64<T> {
    /// A new aligned buffer with the same elements (a plain `Vec` clone could change the
    /// alignment offset).
    fn clone(&self) -> Self {
        let mut c = Self::zeroed(self.len);
        c.copy_from_slice(self);
        c
    }
}

impl<T: PartialEq> PartialEq for Aligned64<T> {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

impl<T> std::fmt::Debug for Aligned64<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Aligned64 {{ len: {} }}", self.len)
    }
}
