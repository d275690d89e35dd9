//! One output field of the native batch as a numpy array that can be lent out: the vector env's
//! step hands the arrays the step wrote to Python as that step's results, without copying them,
//! and the next write of the field goes to another array (ARCHITECTURE.md §6, "Outputs"): the one
//! lent the step before last once nothing in Python can see it, else a new one.
//!
//! A slot holds the field's current array and whether it is lent. Writers ask for a target: the
//! current array, or while it is lent a new uninitialized one of its shape, which becomes current
//! once the write has succeeded ([`Slot::install`]). Every writer of the batch writes every row of
//! every field a step can lend (`Batch::reset`, `reset_each` and `step` gather every env), so an
//! uninitialized target is written whole; `tests/batch.rs` checks that with marker-filled
//! buffers. A `recv` writes only the rows it returns: its new target starts as a copy of the
//! lent array. A write that fails before writing (bad actions, an env that needs a reset) leaves
//! every array as it was. The one failure after the write, a SAME_STEP reset that cannot be
//! drawn (the step is applied and raises), leaves the lent fields at the last step's outputs and
//! the others at this one's until the next write; the step raised, so only a direct look at the
//! batch's arrays (the getters) would see the mix.

use numpy::{Element, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, MutexGuard, PoisonError};

use crate::batch::Pool;

/// The batch's lock, held: the witness that [`Slot`]'s methods other than the getter ask for
/// ([`Slot::install`] asks for it exclusively, so that no array [`Slot::get`] lent out as a
/// reference can be replaced under it). It must be the lock of the batch the slot belongs to:
/// slots are private to `PyBatch`, whose methods pass the guard of their own lock.
pub(crate) type Held<'a, 'b> = &'a MutexGuard<'b, Pool>;

/// Where a write of a field goes: the current array's elements, or those of a new array
/// (`fresh`), which [`Slot::install`] makes current once the write has succeeded.
pub(crate) struct Target<'s, 'py, T> {
    /// The elements, in the array's (C) order.
    pub(crate) slice: &'s mut [T],
    /// The new array behind `slice`, if it is one.
    pub(crate) fresh: Option<Bound<'py, PyArrayDyn<T>>>,
}

/// A field's current array and whether Python holds it as a step result.
///
/// The batch's methods read and replace the array under the batch's lock (they pass the guard,
/// [`Held`]), so they need no lock of the slot's own; the Python getter, which does not hold the
/// batch's lock, reads it under `swap`, which a replacement also holds.
pub(crate) struct Slot<T> {
    /// The current array.
    array: UnsafeCell<Py<PyArrayDyn<T>>>,
    /// Held by the getter while it reads `array` and by [`Slot::install`] while it replaces it
    /// (never across a call that releases the GIL or runs Python code).
    swap: Mutex<()>,
    /// The current array was handed out as a step's result: it is the caller's now, and the next
    /// write goes to a new array.
    lent: AtomicBool,
    /// The field's shape (a new target has it, whatever the caller did to the lent array's).
    shape: Vec<usize>,
    /// The array lent before the current one, kept so that a whole write can reuse it once no
    /// one else holds it ([`Slot::target`]): in a loop that rebinds its results at every step,
    /// the results of the step before last are gone by the next step, so the two arrays take
    /// turns and a step allocates none. Replaced only with `array`, under the same locks.
    spare: UnsafeCell<Option<Py<PyArrayDyn<T>>>>,
}

// SAFETY: `array` is replaced only by `install`, which holds the batch's lock (its `Held`
// witness: a slot belongs to one `PyBatch`, and that batch's methods pass the guard of its own
// lock) and `swap`. Every other read holds one of the two: the batch's methods the batch's lock,
// the getter `swap`. So no read overlaps a replacement, and reads may overlap each other. `Py`
// itself is `Send + Sync`.
#[allow(unsafe_code)]
unsafe impl<T> Sync for Slot<T> {}

impl<T: Element + Copy> Slot<T> {
    /// A slot holding `array` (not lent).
    pub(crate) fn new(array: Bound<'_, PyArrayDyn<T>>) -> Self {
        Self {
            shape: array.shape().to_vec(),
            array: UnsafeCell::new(array.unbind()),
            swap: Mutex::new(()),
            lent: AtomicBool::new(false),
            spare: UnsafeCell::new(None),
        }
    }

    /// The current array (under the batch's lock, for as long as that is held and no
    /// [`Slot::install`] runs).
    pub(crate) fn get<'a, 'py>(&'a self, py: Python<'py>, _held: Held<'a, '_>) -> &'a Bound<'py, PyArrayDyn<T>> {
        // SAFETY: the batch's lock is held, and `install` needs it exclusively, so the array
        // is not replaced while the reference lives
        #[allow(unsafe_code)]
        unsafe { &*self.array.get() }.bind(py)
    }

    /// Where the next write goes: the current array, or while that is lent a new array of the
    /// field's shape, which becomes current by [`Slot::install`] once the write has succeeded.
    /// `whole`: the writer writes every element (a reset or step), and the new array starts
    /// uninitialized; else (a `recv`, which writes some rows) it starts as a copy of the lent
    /// one. An error if the current array is no longer C-contiguous.
    ///
    /// SAFETY (callers): the batch's lock is held until the target's `slice` is dropped, and
    /// `install` is not called before then.
    #[allow(unsafe_code)]
    pub(crate) unsafe fn target<'s, 'py: 's>(
        &'s self,
        py: Python<'py>,
        held: Held<'_, '_>,
        whole: bool,
    ) -> PyResult<Target<'s, 'py, T>> {
        if !whole && self.lent.load(Ordering::Acquire) {
            // SAFETY: the GIL and the batch's lock are held; the copy is numpy's new array,
            // written whole by `copied`, and its slice is the one Rust view of it
            let fresh = unsafe { copied(py, self.get(py, held), &self.shape)? };
            let slice = unsafe { std::slice::from_raw_parts_mut(fresh.data(), fresh.len()) };
            return Ok(Target {
                slice,
                fresh: Some(fresh),
            });
        }
        if !self.lent.load(Ordering::Acquire) {
            // SAFETY: the caller's: the array is not replaced, and the batch writes its current
            // arrays only under its lock, so this is the one Rust view of its elements (Python
            // code holding the array can still write it, as any numpy buffer it shares)
            let slice = unsafe { (*self.array.get()).bind(py).as_slice_mut() }
                .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
            return Ok(Target { slice, fresh: None });
        }
        // SAFETY: uninitialized memory of a plain numeric or bool type, which nothing reads
        // before it is written: the writer only writes it (through a `&mut` slice, whose
        // validity is that of the pointer, not of the bytes behind it) and writes every element
        // before `install` makes it readable, and a failed write drops it unread. The slice
        // points into the array's heap buffer, which lives as long as the array: in `fresh`,
        // then in this slot.
        let (fresh, slice) = unsafe {
            let fresh = match self.take_spare(py) {
                Some(spare) => spare,
                None => PyArrayDyn::<T>::new(py, &self.shape[..], false),
            };
            let slice = std::slice::from_raw_parts_mut(fresh.data(), fresh.len());
            (fresh, slice)
        };
        Ok(Target {
            slice,
            fresh: Some(fresh),
        })
    }

    /// Make `array`, written whole, the current array (not lent); the lent one stays the
    /// caller's, and the slot keeps it as its spare.
    pub(crate) fn install(&self, array: Bound<'_, PyArrayDyn<T>>, _held: &mut MutexGuard<'_, Pool>) {
        let old = {
            let _swap = self.swap.lock().unwrap_or_else(PoisonError::into_inner);
            // SAFETY: the batch's lock and `swap` are held: no other read or replacement runs
            #[allow(unsafe_code)]
            let lent = std::mem::replace(unsafe { &mut *self.array.get() }, array.unbind());
            // SAFETY: as above (the spare is touched only under the batch's lock)
            #[allow(unsafe_code)]
            unsafe { &mut *self.spare.get() }.replace(lent)
        };
        self.lent.store(false, Ordering::Release);
        // dropped with `swap` unlocked: the last reference's drop can run Python code (a weakref
        // callback), which may read this slot through the getter
        drop(old);
    }

    /// The spare, if no one but the slot holds it (no reference, no view, no weak reference:
    /// nothing in Python can see it) and it is still an array of the field's shape, C-contiguous
    /// and writeable, as a new array would be; it is then taken out (a failed write drops it).
    ///
    /// SAFETY (callers): the batch's lock is held.
    #[allow(unsafe_code)]
    unsafe fn take_spare<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArrayDyn<T>>> {
        // SAFETY: the caller's: the spare is touched only under the batch's lock
        let slot = unsafe { &mut *self.spare.get() };
        let spare = slot.as_ref()?.bind(py);
        // SAFETY: `spare` is a live numpy array; its fields are read, not changed
        let fields = unsafe { &(*spare.as_array_ptr()).fields };
        // SAFETY: a live object's reference count, read with the GIL held
        let unshared = unsafe { pyo3::ffi::Py_REFCNT(spare.as_ptr()) } == 1;
        let usable = unshared
            && fields.weakreflist.is_null()
            && spare.shape() == &self.shape[..]
            && spare.is_c_contiguous()
            && fields.flags & numpy::npyffi::NPY_ARRAY_WRITEABLE != 0;
        if !usable {
            return None;
        }
        slot.take().map(|a| a.into_bound(py))
    }

    /// The current array as a step result: the array itself, now lent (the next write goes to a
    /// new one), or a copy of the field's shape when it is already lent, so that two results
    /// never share an array; an error if a lent array was made non-contiguous in place.
    pub(crate) fn lend<'py>(&self, py: Python<'py>, held: Held<'_, '_>) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
        let current = self.get(py, held);
        if self.lent.swap(true, Ordering::AcqRel) {
            // SAFETY: the GIL is held, so no Python code writes the array while it is read
            #[allow(unsafe_code)]
            return unsafe { copied(py, current, &self.shape) };
        }
        Ok(current.clone())
    }

    /// The field's shape.
    pub(crate) fn shape(&self) -> &[usize] {
        &self.shape
    }
}

/// A new numpy-owned array of `shape` holding `src`'s elements (numpy allocates it: no Rust
/// buffer and capsule behind it, about half the cost of `to_owned_array().into_pyarray()` for
/// the small arrays of a step's infos); an error if `src` is not C-contiguous or holds another
/// number of elements.
///
/// SAFETY (callers): nothing writes `src` during the call: the batch writes its arrays only under
/// its lock, which the caller holds, and Python code cannot run while this holds the GIL.
#[allow(unsafe_code)]
pub(crate) unsafe fn copied<'py, T: Element + Copy>(
    py: Python<'py>,
    src: &Bound<'py, PyArrayDyn<T>>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let err = |e: numpy::AsSliceError| pyo3::exceptions::PyValueError::new_err(e.to_string());
    // SAFETY: see above; the new array is written whole by the memcpy before anything can read it
    unsafe {
        let from = src.as_slice().map_err(err)?;
        let out = PyArrayDyn::<T>::new(py, shape, false);
        let to = out.as_slice_mut().map_err(err)?;
        if from.len() != to.len() {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "an output array holds {} elements, its field {}",
                from.len(),
                to.len()
            )));
        }
        to.copy_from_slice(from);
        Ok(out)
    }
}

/// The getter of a `#[pyo3(get)]` slot field: the current array (read under `swap`: the getter
/// does not hold the batch's lock).
impl<'py, T: Element + Copy> IntoPyObject<'py> for &Slot<T> {
    type Target = PyArrayDyn<T>;
    type Output = Bound<'py, PyArrayDyn<T>>;
    type Error = std::convert::Infallible;

    fn into_pyobject(self, py: Python<'py>) -> Result<Self::Output, Self::Error> {
        let _swap = self.swap.lock().unwrap_or_else(PoisonError::into_inner);
        // SAFETY: `swap` is held, so `install` cannot replace the array meanwhile
        #[allow(unsafe_code)]
        Ok(unsafe { &*self.array.get() }.bind(py).clone())
    }
}
