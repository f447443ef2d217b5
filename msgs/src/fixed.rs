//! Fixed-capacity containers with a flat `#[repr(C)]` layout.
//!
//! Large messages (scans, grids, points, paths) hold their payload in a [`FixedVec`]: a length and
//! an inline array, no pointer. A message built of these is one contiguous block of plain data, so a
//! local reader can use it in place from shared memory, and the serde encoding writes only the
//! used part (`len` items), so the wire stays small.

use std::fmt;
use std::marker::PhantomData;
use std::ops::{Deref, DerefMut};

use serde::de::{self, SeqAccess, Visitor};
use serde::ser::SerializeSeq;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// The container is full: `capacity` items are already stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("capacity of {capacity} items exceeded")]
pub struct CapacityError {
    /// The fixed capacity of the container.
    pub capacity: usize,
}

/// A vector of at most `N` items stored inline, with a `#[repr(C)]` layout.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct FixedVec<T: Copy, const N: usize> {
    len: u32,
    items: [T; N],
}

// SAFETY: an all-zero `FixedVec` is a valid empty vector (`len == 0`) whose unused slots are zeroed
// `T`s, which are valid because `T: Zeroable`.
unsafe impl<T: Copy + bytemuck::Zeroable, const N: usize> bytemuck::Zeroable for FixedVec<T, N> {}

impl<T: Copy + bytemuck::Zeroable, const N: usize> FixedVec<T, N> {
    /// The number of items this vector can hold.
    pub const CAPACITY: usize = N;

    /// An empty vector.
    pub fn new() -> Self {
        bytemuck::Zeroable::zeroed()
    }

    /// A vector holding a copy of `items`, or an error if there are more than `N`.
    pub fn from_slice(items: &[T]) -> Result<Self, CapacityError> {
        let mut v = Self::new();
        v.extend_from_slice(items)?;
        Ok(v)
    }

    /// Appends one item.
    pub fn push(&mut self, item: T) -> Result<(), CapacityError> {
        let len = self.len as usize;
        if len >= N {
            return Err(CapacityError { capacity: N });
        }
        self.items[len] = item;
        self.len += 1;
        Ok(())
    }

    /// Appends all of `items`, or none of them if they do not fit.
    pub fn extend_from_slice(&mut self, items: &[T]) -> Result<(), CapacityError> {
        let len = self.len as usize;
        if len + items.len() > N {
            return Err(CapacityError { capacity: N });
        }
        self.items[len..len + items.len()].copy_from_slice(items);
        self.len = (len + items.len()) as u32;
        Ok(())
    }

    /// Removes every item.
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Sets the length to `len` (at most `N`), filling new slots with `fill`.
    pub fn resize(&mut self, len: usize, fill: T) -> Result<(), CapacityError> {
        if len > N {
            return Err(CapacityError { capacity: N });
        }
        let old = self.len as usize;
        if len > old {
            self.items[old..len].fill(fill);
        }
        self.len = len as u32;
        Ok(())
    }
}

impl<T: Copy + bytemuck::Zeroable, const N: usize> Default for FixedVec<T, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Copy, const N: usize> Deref for FixedVec<T, N> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        &self.items[..(self.len as usize).min(N)]
    }
}

impl<T: Copy, const N: usize> DerefMut for FixedVec<T, N> {
    fn deref_mut(&mut self) -> &mut [T] {
        &mut self.items[..(self.len as usize).min(N)]
    }
}

impl<T: Copy + PartialEq, const N: usize> PartialEq for FixedVec<T, N> {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

impl<T: Copy + fmt::Debug, const N: usize> fmt::Debug for FixedVec<T, N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

impl<T: Copy + Serialize, const N: usize> Serialize for FixedVec<T, N> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut seq = serializer.serialize_seq(Some(self.len()))?;
        for item in self.iter() {
            seq.serialize_element(item)?;
        }
        seq.end()
    }
}

impl<'de, T, const N: usize> Deserialize<'de> for FixedVec<T, N>
where
    T: Copy + bytemuck::Zeroable + Deserialize<'de>,
{
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct V<T, const N: usize>(PhantomData<T>);
        impl<'de, T, const N: usize> Visitor<'de> for V<T, N>
        where
            T: Copy + bytemuck::Zeroable + Deserialize<'de>,
        {
            type Value = FixedVec<T, N>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "a sequence of at most {N} items")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
                let mut out = FixedVec::<T, N>::new();
                while let Some(item) = seq.next_element()? {
                    out.push(item).map_err(|_| {
                        de::Error::invalid_length(N + 1, &format!("at most {N} items").as_str())
                    })?;
                }
                Ok(out)
            }
        }
        deserializer.deserialize_seq(V::<T, N>(PhantomData))
    }
}

/// A short UTF-8 string of at most `N` bytes stored inline (node names, causes, errors).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct Text<const N: usize> {
    len: u32,
    bytes: [u8; N],
}

// SAFETY: all-zero is the empty string.
unsafe impl<const N: usize> bytemuck::Zeroable for Text<N> {}

impl<const N: usize> Text<N> {
    /// The text `s`, cut at the last character boundary that fits in `N` bytes.
    pub fn new(s: &str) -> Self {
        let mut end = s.len().min(N);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        let mut t: Self = bytemuck::Zeroable::zeroed();
        t.bytes[..end].copy_from_slice(&s.as_bytes()[..end]);
        t.len = end as u32;
        t
    }

    /// The text as a string slice.
    pub fn as_str(&self) -> &str {
        // Only `new` writes the bytes, always on a char boundary; a corrupt length from outside
        // (shared memory) degrades to the longest valid prefix rather than panicking.
        let bytes = &self.bytes[..(self.len as usize).min(N)];
        match std::str::from_utf8(bytes) {
            Ok(s) => s,
            Err(e) => std::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or_default(),
        }
    }
}

impl<const N: usize> Default for Text<N> {
    fn default() -> Self {
        bytemuck::Zeroable::zeroed()
    }
}

impl<const N: usize> PartialEq for Text<N> {
    fn eq(&self, other: &Self) -> bool {
        self.as_str() == other.as_str()
    }
}

impl<const N: usize> fmt::Debug for Text<N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.as_str(), f)
    }
}

impl<const N: usize> fmt::Display for Text<N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl<const N: usize> Serialize for Text<N> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.as_str())
    }
}

impl<'de, const N: usize> Deserialize<'de> for Text<N> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let s = String::deserialize(deserializer)?;
        if s.len() > N {
            return Err(de::Error::invalid_length(
                s.len(),
                &format!("at most {N} bytes").as_str(),
            ));
        }
        Ok(Text::new(&s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn push_stops_at_capacity() {
        let mut v = FixedVec::<u8, 3>::new();
        for i in 0..3 {
            v.push(i).unwrap();
        }
        assert_eq!(v.push(9), Err(CapacityError { capacity: 3 }));
        assert_eq!(&*v, &[0, 1, 2]);
        assert!(FixedVec::<u8, 2>::from_slice(&[1, 2, 3]).is_err());
    }

    #[test]
    fn text_cuts_on_a_char_boundary() {
        let t = Text::<4>::new("aéé");
        assert_eq!(t.as_str(), "aé");
        assert_eq!(Text::<8>::new("stop").as_str(), "stop");
    }
}
