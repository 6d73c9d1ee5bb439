//! [`LeanStatic`]: iceoryx2's file static storage (a service's static config, a node's
//! details, a port's lifetime tag) without a descriptor kept open. The world holds one
//! node and five services per drone, each port with its tag: kept open, those files cost
//! ten descriptors per drone, which with 1024 drones passes the usual hard limit of 20 000.
//! A static storage never changes once written, so its bytes are kept in memory instead of
//! its file; the file is written and removed exactly as the `file` storage does (it is that
//! storage, closed after each step), so `ipc` agents read it unchanged.
#![allow(unsafe_code)]
use core::ptr::NonNull;
use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;

use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_system_types::file_name::FileName;
use iceoryx2_bb_system_types::path::Path;
use iceoryx2_cal::named_concept::{
    NamedConcept, NamedConceptBuilder, NamedConceptDoesExistError, NamedConceptListError,
    NamedConceptMgmt, NamedConceptPathHintRemoveError, NamedConceptRemoveError,
};
use iceoryx2_cal::static_storage::file;
use iceoryx2_cal::static_storage::{
    StaticStorage, StaticStorageBuilder, StaticStorageCreateError, StaticStorageLocked,
    StaticStorageOpenError, StaticStorageReadError, StaticStorageUnlockError, StaticStorageView,
};

/// A static storage whose contents are held in memory (see the module doc).
#[derive(Debug)]
pub struct LeanStatic {
    name: FileName,
    config: file::Configuration,
    has_ownership: AtomicBool,
    view: View,
}

/// The contents of a [`LeanStatic`].
pub struct View {
    contents: Vec<u8>,
}

// iceoryx2 formats every builder and port with `{:?}` when it creates one (its error
// origin), and that Debug holds the node's static storage: printing the contents byte by
// byte was about an eighth of the world's CPU while it created the drones' services.
impl std::fmt::Debug for View {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("View")
            .field("len", &self.contents.len())
            .finish()
    }
}

impl Abandonable for View {
    unsafe fn abandon_in_place(mut this: NonNull<Self>) {
        // SAFETY: the caller owns `this` and will not use it again.
        unsafe { core::ptr::drop_in_place(this.as_mut()) };
    }
}

impl StaticStorageView for View {
    fn len(&self) -> u64 {
        self.contents.len() as u64
    }

    fn is_empty(&self) -> bool {
        self.contents.is_empty()
    }

    fn read(&self, content: &mut [u8]) -> Result<(), StaticStorageReadError> {
        let Some(dst) = content.get_mut(..self.contents.len()) else {
            return Err(StaticStorageReadError::BufferTooSmall);
        };
        dst.copy_from_slice(&self.contents);
        Ok(())
    }
}

/// Reads a `file` storage's contents and lets it go without removing it (its descriptor
/// closes with it).
fn take(inner: file::Storage) -> Result<Vec<u8>, StaticStorageReadError> {
    let mut contents = vec![0u8; inner.len() as usize];
    let read = inner.read(&mut contents);
    inner.release_ownership();
    drop(inner);
    read.map(|()| contents)
}

impl LeanStatic {
    fn from_file(
        inner: file::Storage,
        config: file::Configuration,
        owned: bool,
    ) -> Result<Self, StaticStorageReadError> {
        let name = *inner.name();
        let contents = take(inner)?;
        Ok(LeanStatic {
            name,
            config,
            has_ownership: AtomicBool::new(owned),
            view: View { contents },
        })
    }
}

impl Abandonable for LeanStatic {
    unsafe fn abandon_in_place(mut this: NonNull<Self>) {
        // SAFETY: the caller owns `this`; abandoning must not remove the file.
        let this = unsafe { this.as_mut() };
        this.has_ownership.store(false, Ordering::Relaxed);
        // SAFETY: `this` is valid and not used again; without ownership the drop removes
        // nothing, it only frees the bytes held in memory.
        unsafe { core::ptr::drop_in_place(this) };
    }
}

impl Drop for LeanStatic {
    fn drop(&mut self) {
        if self.has_ownership.load(Ordering::Relaxed) {
            // SAFETY: this storage owns the file (it created it and kept ownership).
            let _ = unsafe { file::Storage::remove_cfg(&self.name, &self.config) };
        }
    }
}

impl NamedConcept for LeanStatic {
    fn name(&self) -> &FileName {
        &self.name
    }
}

impl NamedConceptMgmt for LeanStatic {
    type Configuration = file::Configuration;

    unsafe fn remove_cfg(
        name: &FileName,
        config: &Self::Configuration,
    ) -> Result<bool, NamedConceptRemoveError> {
        // SAFETY: the caller's contract is the `file` storage's.
        unsafe { file::Storage::remove_cfg(name, config) }
    }

    fn does_exist_cfg(
        name: &FileName,
        config: &Self::Configuration,
    ) -> Result<bool, NamedConceptDoesExistError> {
        file::Storage::does_exist_cfg(name, config)
    }

    fn list_cfg(config: &Self::Configuration) -> Result<Vec<FileName>, NamedConceptListError> {
        file::Storage::list_cfg(config)
    }

    fn remove_path_hint(value: &Path) -> Result<(), NamedConceptPathHintRemoveError> {
        file::Storage::remove_path_hint(value)
    }
}

impl StaticStorageView for LeanStatic {
    fn len(&self) -> u64 {
        self.view.len()
    }

    fn is_empty(&self) -> bool {
        self.view.is_empty()
    }

    fn read(&self, content: &mut [u8]) -> Result<(), StaticStorageReadError> {
        self.view.read(content)
    }
}

impl StaticStorage for LeanStatic {
    type Builder = Builder;
    type Locked = Locked;
    type View = View;

    fn view(&self) -> &Self::View {
        &self.view
    }

    fn release_ownership(&self) {
        self.has_ownership.store(false, Ordering::Relaxed);
    }

    fn acquire_ownership(&self) {
        self.has_ownership.store(true, Ordering::Relaxed);
    }
}

/// Builds a [`LeanStatic`] through the `file` storage's builder.
#[derive(Debug)]
pub struct Builder {
    inner: file::Builder,
    config: file::Configuration,
    has_ownership: bool,
}

impl NamedConceptBuilder<LeanStatic> for Builder {
    fn new(name: &FileName) -> Self {
        Builder {
            inner: <file::Builder as NamedConceptBuilder<file::Storage>>::new(name),
            config: file::Configuration::default(),
            has_ownership: true,
        }
    }

    fn config(mut self, config: &file::Configuration) -> Self {
        self.inner =
            <file::Builder as NamedConceptBuilder<file::Storage>>::config(self.inner, config);
        self.config = config.clone();
        self
    }
}

impl StaticStorageBuilder<LeanStatic> for Builder {
    fn has_ownership(mut self, value: bool) -> Self {
        self.inner = self.inner.has_ownership(value);
        self.has_ownership = value;
        self
    }

    fn create_locked(self) -> Result<Locked, StaticStorageCreateError> {
        Ok(Locked {
            inner: self.inner.create_locked()?,
            config: self.config,
            has_ownership: self.has_ownership,
        })
    }

    fn open(self, timeout: Duration) -> Result<LeanStatic, StaticStorageOpenError> {
        let inner = self.inner.open(timeout)?;
        LeanStatic::from_file(inner, self.config, false).map_err(|_| StaticStorageOpenError::Read)
    }
}

/// A [`LeanStatic`] being written (the `file` storage's locked state).
#[derive(Debug)]
pub struct Locked {
    inner: file::Locked,
    config: file::Configuration,
    has_ownership: bool,
}

impl Abandonable for Locked {
    unsafe fn abandon_in_place(mut this: NonNull<Self>) {
        // SAFETY: the caller owns `this` and will not use it again.
        let this = unsafe { this.as_mut() };
        // SAFETY: the inner storage is abandoned with its owner, never used again.
        unsafe { file::Locked::abandon_in_place(NonNull::from_mut(&mut this.inner)) };
    }
}

impl NamedConcept for Locked {
    fn name(&self) -> &FileName {
        self.inner.name()
    }
}

impl StaticStorageLocked<LeanStatic> for Locked {
    fn unlock(self, contents: &[u8]) -> Result<LeanStatic, StaticStorageUnlockError> {
        let inner = self.inner.unlock(contents)?;
        LeanStatic::from_file(inner, self.config, self.has_ownership)
            .map_err(|_| StaticStorageUnlockError::InternalError)
    }
}
