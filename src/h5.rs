//! Typed HDF5 datasets for particle fields: scalars as `T[N]`, vectors as `f64[N,3]`.

use glam::DVec3;
use hdf5::{Group, H5Type};

/// A field type that has an HDF5 dataset layout.
pub trait H5Field: Sized + Copy {
    /// Dataset type name, for the schema and `inspect`.
    const TYPE: &'static str;
    /// Trailing dimension (1 for scalars, 3 for vectors).
    const WIDTH: usize;
    /// Write `data` as dataset `name` of `group`.
    fn write(group: &Group, name: &str, data: &[Self]) -> hdf5::Result<()>;
    /// Read dataset `name` of `group`.
    fn read(group: &Group, name: &str) -> hdf5::Result<Vec<Self>>;
}

fn write_1d<T: H5Type + Copy>(group: &Group, name: &str, data: &[T]) -> hdf5::Result<()> {
    let ds = group.new_dataset::<T>().shape(data.len()).create(name)?;
    if !data.is_empty() {
        ds.write_raw(data)?;
    }
    Ok(())
}

fn read_1d<T: H5Type + Copy>(group: &Group, name: &str) -> hdf5::Result<Vec<T>> {
    let ds = group.dataset(name)?;
    if ds.ndim() != 1 {
        return Err(format!("{name}: expected a 1-D dataset, found shape {:?}", ds.shape()).into());
    }
    if ds.size() == 0 {
        return Ok(Vec::new());
    }
    ds.read_raw::<T>()
}

macro_rules! scalar_field {
    ($t:ty, $name:literal) => {
        impl H5Field for $t {
            const TYPE: &'static str = $name;
            const WIDTH: usize = 1;
            fn write(group: &Group, name: &str, data: &[Self]) -> hdf5::Result<()> {
                write_1d(group, name, data)
            }
            fn read(group: &Group, name: &str) -> hdf5::Result<Vec<Self>> {
                read_1d(group, name)
            }
        }
    };
}

scalar_field!(u64, "u64");
scalar_field!(u32, "u32");
scalar_field!(u8, "u8");
scalar_field!(f64, "f64");

impl H5Field for DVec3 {
    const TYPE: &'static str = "f64";
    const WIDTH: usize = 3;
    fn write(group: &Group, name: &str, data: &[Self]) -> hdf5::Result<()> {
        write_vec3(group, name, data)
    }
    fn read(group: &Group, name: &str) -> hdf5::Result<Vec<Self>> {
        read_vec3(group, name)
    }
}

/// Write `&[DVec3]` as an `f64[N,3]` dataset.
pub fn write_vec3(group: &Group, name: &str, data: &[DVec3]) -> hdf5::Result<()> {
    let flat: &[f64] = bytemuck::cast_slice(data);
    let ds = group.new_dataset::<f64>().shape((data.len(), 3)).create(name)?;
    if !data.is_empty() {
        ds.write_raw(flat)?;
    }
    Ok(())
}

/// Read an `f64[N,3]` dataset.
pub fn read_vec3(group: &Group, name: &str) -> hdf5::Result<Vec<DVec3>> {
    let ds = group.dataset(name)?;
    let shape = ds.shape();
    if shape.len() != 2 || shape[1] != 3 {
        return Err(format!("{name}: expected shape (N, 3), found {shape:?}").into());
    }
    if shape[0] == 0 {
        return Ok(Vec::new());
    }
    let flat = ds.read_raw::<f64>()?;
    Ok(flat.chunks_exact(3).map(|c| DVec3::new(c[0], c[1], c[2])).collect())
}

/// Write a scalar attribute.
pub fn attr<T: H5Type>(loc: &hdf5::Location, name: &str, value: T) -> hdf5::Result<()> {
    loc.new_attr::<T>().create(name)?.write_scalar(&value)
}

/// Write a string attribute (variable-length UTF-8).
pub fn attr_str(loc: &hdf5::Location, name: &str, value: &str) -> hdf5::Result<()> {
    let v: hdf5::types::VarLenUnicode =
        value.parse().map_err(|e| hdf5::Error::from(format!("attribute {name}: {e}")))?;
    loc.new_attr::<hdf5::types::VarLenUnicode>().create(name)?.write_scalar(&v)
}

/// Read a scalar attribute.
pub fn read_attr<T: H5Type>(loc: &hdf5::Location, name: &str) -> hdf5::Result<T> {
    loc.attr(name)?.read_scalar::<T>()
}

/// Read a string attribute.
pub fn read_attr_str(loc: &hdf5::Location, name: &str) -> hdf5::Result<String> {
    let v: hdf5::types::VarLenUnicode = loc.attr(name)?.read_scalar()?;
    Ok(v.as_str().to_string())
}

/// Held while HDF5 opens or creates a file and its descriptors are sealed (see [`open`]), and
/// by code that spawns child processes ([`spawn_guard`]), so no child is born in between.
static SEAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Hold this while spawning a child process from a process that also opens HDF5 files (the
/// campaign runner, tests): no HDF5 descriptor can then be open without close-on-exec.
pub fn spawn_guard() -> std::sync::MutexGuard<'static, ()> {
    SEAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Mark every descriptor of this process above stderr close-on-exec. The HDF5 C library opens
/// its files without `O_CLOEXEC` and locks them (`flock`); a child process spawned while such a
/// descriptor is open would inherit it, and the lock would outlive the writer's close until the
/// child exits. Rust's own descriptors are close-on-exec already, so this changes only HDF5's.
pub fn seal_descriptors() {
    let Ok(dir) = std::fs::read_dir("/proc/self/fd") else { return };
    for fd in dir.filter_map(|e| e.ok()?.file_name().to_str()?.parse::<i32>().ok()) {
        if fd <= 2 {
            continue;
        }
        // SAFETY: fcntl on a descriptor number only reads or sets its flags; a number that
        // closed meanwhile (the listing's own) returns an error, which is ignored.
        unsafe {
            let flags = libc::fcntl(fd, libc::F_GETFD);
            if flags >= 0 && flags & libc::FD_CLOEXEC == 0 {
                libc::fcntl(fd, libc::F_SETFD, flags | libc::FD_CLOEXEC);
            }
        }
    }
}

/// Close every descriptor above stderr that this process inherited (call first thing in
/// `main`): a parent's HDF5 file descriptor, inherited by accident, would otherwise keep that
/// file locked as long as this process lives.
pub fn close_inherited() {
    let Ok(dir) = std::fs::read_dir("/proc/self/fd") else { return };
    let fds: Vec<i32> =
        dir.filter_map(|e| e.ok()?.file_name().to_str()?.parse::<i32>().ok()).filter(|&fd| fd > 2).collect();
    for fd in fds {
        // SAFETY: at the start of main no descriptor above stderr belongs to this program
        // (Rust opens none before main); the listing's own descriptor, closed by then, gives
        // EBADF, which is ignored.
        unsafe {
            libc::close(fd);
        }
    }
}

/// Open an HDF5 file for reading, its descriptors sealed against child processes.
pub fn open(path: &std::path::Path) -> hdf5::Result<hdf5::File> {
    let _g = spawn_guard();
    let f = hdf5::File::open(path);
    seal_descriptors();
    f
}

/// Why an HDF5 file did not open, in words: locked by another process, not an HDF5 file at
/// all, or an HDF5 file that is truncated or damaged.
pub fn open_failure(path: &std::path::Path, e: &hdf5::Error) -> String {
    let text = e.to_string();
    if text.contains("unable to lock") || text.contains("lock file") {
        return "locked by another process (a job still writing or holding it open); \
                try again once it has finished"
            .into();
    }
    use std::io::Read;
    let mut head = Vec::new();
    match std::fs::File::open(path) {
        Err(io) => return format!("cannot open: {io}"),
        Ok(f) => {
            let _ = f.take(1 << 16).read_to_end(&mut head);
        }
    }
    // The HDF5 signature sits at offset 0, 512, 1024, 2048, ...
    const SIG: &[u8] = b"\x89HDF\r\n\x1a\n";
    let signed = std::iter::once(0).chain((9..17).map(|k| 1usize << k)).any(|o| head.get(o..o + 8) == Some(SIG));
    if !signed {
        return "not an HDF5 file".into();
    }
    let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    format!("an HDF5 file that does not open ({size} bytes): truncated or damaged")
}

/// A counter that makes each in-memory file's name unique within the process.
static IMAGE_SEQ: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// An HDF5 file's bytes, in the buffer the core driver built it in (freed on drop).
pub struct Image {
    ptr: *mut u8,
    len: usize,
}

// SAFETY: the buffer is owned by the Image alone once the driver has closed the file.
unsafe impl Send for Image {}

impl std::ops::Deref for Image {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        if self.len == 0 {
            return &[];
        }
        // SAFETY: ptr holds at least len initialised bytes (the file's size), owned by self.
        unsafe { std::slice::from_raw_parts(self.ptr, self.len) }
    }
}

impl Drop for Image {
    fn drop(&mut self) {
        // SAFETY: allocated by libc (the callbacks below), freed once.
        unsafe { libc::free(self.ptr.cast()) };
    }
}

/// Where the core driver's buffer is, for the file-image callbacks.
struct Capture {
    ptr: *mut std::ffi::c_void,
    /// Bytes allocated at `ptr`.
    len: usize,
    kept: bool,
}

mod callbacks {
    //! File-image callbacks (`H5Pset_file_image_callbacks`): the core driver allocates its
    //! buffer with libc here, and at the file's close hands it over instead of freeing it, so
    //! the bytes are written from the buffer they were built in (no second copy).
    use super::Capture;
    use hdf5_sys::h5fd::H5FD_file_image_op_t::{self, H5FD_FILE_IMAGE_OP_FILE_CLOSE};
    use std::ffi::c_void;

    pub extern "C" fn malloc(size: usize, _op: H5FD_file_image_op_t, udata: *mut c_void) -> *mut c_void {
        // SAFETY: udata is the Capture that outlives the file; malloc is libc's.
        unsafe {
            let p = libc::malloc(size.max(1));
            let c = &mut *(udata as *mut Capture);
            (c.ptr, c.len) = (p, size);
            p
        }
    }
    pub extern "C" fn memcpy(
        dest: *mut c_void,
        src: *const c_void,
        size: usize,
        _op: H5FD_file_image_op_t,
        _udata: *mut c_void,
    ) -> *mut c_void {
        // SAFETY: the driver passes valid, non-overlapping buffers of `size` bytes.
        unsafe { libc::memcpy(dest, src, size) }
    }
    pub extern "C" fn realloc(
        ptr: *mut c_void,
        size: usize,
        _op: H5FD_file_image_op_t,
        udata: *mut c_void,
    ) -> *mut c_void {
        // SAFETY: ptr is null or came from these callbacks; udata as above.
        unsafe {
            let p = libc::realloc(ptr, size.max(1));
            if !p.is_null() {
                let c = &mut *(udata as *mut Capture);
                (c.ptr, c.len) = (p, size);
            }
            p
        }
    }
    pub extern "C" fn free(ptr: *mut c_void, op: H5FD_file_image_op_t, udata: *mut c_void) -> hdf5_sys::h5::herr_t {
        // SAFETY: as above.
        unsafe {
            let c = &mut *(udata as *mut Capture);
            if op == H5FD_FILE_IMAGE_OP_FILE_CLOSE && ptr == c.ptr {
                c.kept = true;
            } else {
                if ptr == c.ptr {
                    (c.ptr, c.len) = (std::ptr::null_mut(), 0);
                }
                libc::free(ptr);
            }
        }
        0
    }
    pub unsafe extern "C" fn udata_copy(udata: *mut c_void) -> *mut c_void {
        udata
    }
    pub unsafe extern "C" fn udata_free(_udata: *mut c_void) -> hdf5_sys::h5::herr_t {
        0
    }
}

/// Build an HDF5 file in memory (the core driver without a backing store) with `build`, sign
/// every dataset with its checksum ([`sign`]) and return the file's bytes. No byte reaches a
/// disk inside the HDF5 library, so a full disk or a quota meets the caller's `std::fs` write
/// as an ordinary `io::Error` (HDF5 does not survive a failed flush at close: it crashed).
/// The bytes stay in the driver's own buffer (file-image callbacks), so a snapshot costs its
/// size in memory once, not twice.
pub fn image(build: impl FnOnce(&hdf5::File) -> anyhow::Result<()>) -> anyhow::Result<Image> {
    use hdf5::file::FileCloseDegree;
    let seq = IMAGE_SEQ.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let name = format!("dembreak-image-{}-{seq}", std::process::id());
    let mut capture = Box::new(Capture { ptr: std::ptr::null_mut(), len: 0, kept: false });
    let fapl = hdf5::plist::FileAccess::build()
        .core_options(1 << 20, false)
        .fclose_degree(FileCloseDegree::Strong)
        .finish()?;
    let mut cb = hdf5_sys::h5fd::H5FD_file_image_callbacks_t {
        image_malloc: Some(callbacks::malloc),
        image_memcpy: Some(callbacks::memcpy),
        image_realloc: Some(callbacks::realloc),
        image_free: Some(callbacks::free),
        udata_copy: Some(callbacks::udata_copy),
        udata_free: Some(callbacks::udata_free),
        udata: (&mut *capture as *mut Capture).cast(),
    };
    let fapl_id = fapl.id();
    // SAFETY: a valid property list and callbacks whose udata (the boxed Capture) outlives
    // every file opened with it.
    let r = hdf5::sync::sync(|| unsafe { hdf5_sys::h5p::H5Pset_file_image_callbacks(fapl_id, &mut cb) });
    if r < 0 {
        anyhow::bail!("cannot set the in-memory file's callbacks");
    }
    // Created from the property list itself: hdf5-metno's builder would rebuild the list from
    // the settings it knows, without the callbacks.
    let cname = std::ffi::CString::new(name)?;
    let file = {
        let _g = spawn_guard();
        // SAFETY: a NUL-terminated name and valid property lists; the new id is handed to
        // `from_id`, which takes its one reference.
        let id = hdf5::sync::sync(|| unsafe {
            hdf5_sys::h5f::H5Fcreate(cname.as_ptr(), hdf5_sys::h5f::H5F_ACC_TRUNC, hdf5_sys::h5p::H5P_DEFAULT, fapl_id)
        });
        if id < 0 {
            anyhow::bail!("cannot create the in-memory file");
        }
        // SAFETY: as above.
        unsafe { hdf5::from_id::<hdf5::File>(id)? }
    };
    drop(fapl);
    let result = build(&file).and_then(|_| Ok(sign(&file)?)).and_then(|_| Ok(file.flush()?));
    let size = result.and_then(|_| {
        let id = file.id();
        // The image's size (the end of the allocated address space, not of the driver's
        // buffer, which grows in steps of the increment): asked without a buffer, nothing is
        // copied.
        // SAFETY: an open file; a null buffer of length 0 asks for the size only.
        let n = hdf5::sync::sync(|| unsafe { hdf5_sys::h5f::H5Fget_file_image(id, std::ptr::null_mut(), 0) });
        if n < 0 {
            anyhow::bail!("cannot size the in-memory file");
        }
        Ok(n as usize)
    });
    let closed = file.close();
    // HDF5 keeps the blocks it freed in its own free lists (the scene text's global-heap
    // copies, 2.5 times its size, among them): hand them back, so that a run holds no more
    // after its first snapshot than before it.
    // SAFETY: no arguments; the library is initialised (a file was just open).
    hdf5::sync::sync(|| unsafe { hdf5_sys::h5::H5garbage_collect() });
    let mut image = Image { ptr: if capture.kept { capture.ptr.cast() } else { std::ptr::null_mut() }, len: 0 };
    let size = size?;
    closed?;
    if image.ptr.is_null() {
        anyhow::bail!("the in-memory file's buffer was not handed over at close");
    }
    if size > capture.len {
        // Space allocated but never written lies beyond the driver's buffer: zeros, as
        // H5Fget_file_image would give.
        // SAFETY: the buffer is ours now (kept at close); grown and its new tail zeroed.
        unsafe {
            let p = libc::realloc(image.ptr.cast(), size).cast::<u8>();
            if p.is_null() {
                anyhow::bail!("cannot grow the in-memory file's buffer");
            }
            std::ptr::write_bytes(p.add(capture.len), 0, size - capture.len);
            image.ptr = p;
        }
    }
    image.len = size;
    Ok(image)
}

/// Name of the checksum attribute every dataset of a snapshot carries: CRC-32 (IEEE) of the
/// dataset's dimensions (u64, little-endian) followed by its raw bytes as stored.
pub const CHECKSUM: &str = "crc32";

/// The raw bytes of a dataset in its stored type (no conversion).
fn raw_bytes(ds: &hdf5::Dataset) -> hdf5::Result<Vec<u8>> {
    let n = ds.size();
    let id = ds.id();
    hdf5::sync::sync(|| {
        // SAFETY: `id` is an open dataset; the buffer holds n elements of the dataset's own
        // (fixed-size) type, which H5Dread fills without conversion.
        unsafe {
            let tid = hdf5_sys::h5d::H5Dget_type(id);
            if tid < 0 {
                return Err("cannot read the dataset's type".into());
            }
            let mut buf = vec![0u8; hdf5_sys::h5t::H5Tget_size(tid) * n];
            let r = if n == 0 {
                0
            } else {
                hdf5_sys::h5d::H5Dread(
                    id,
                    tid,
                    hdf5_sys::h5s::H5S_ALL,
                    hdf5_sys::h5s::H5S_ALL,
                    hdf5_sys::h5p::H5P_DEFAULT,
                    buf.as_mut_ptr().cast(),
                )
            };
            hdf5_sys::h5t::H5Tclose(tid);
            if r < 0 {
                return Err("cannot read the dataset's data".into());
            }
            Ok(buf)
        }
    })
}

/// The checksum of a dataset as stored now.
fn checksum(ds: &hdf5::Dataset) -> hdf5::Result<u32> {
    let mut crc = flate2::Crc::new();
    for d in ds.shape() {
        crc.update(&(d as u64).to_le_bytes());
    }
    crc.update(&raw_bytes(ds)?);
    Ok(crc.sum())
}

/// Every dataset under `group`, depth first in name order, with its path from the root.
fn datasets(group: &Group, prefix: &str, out: &mut Vec<(String, hdf5::Dataset)>) -> hdf5::Result<()> {
    for name in group.member_names()? {
        let path = format!("{prefix}/{name}");
        match group.loc_type_by_name(&name)? {
            hdf5::LocationType::Group => datasets(&group.group(&name)?, &path, out)?,
            hdf5::LocationType::Dataset => out.push((path, group.dataset(&name)?)),
            _ => {}
        }
    }
    Ok(())
}

/// Give every dataset of `file` its [`CHECKSUM`] attribute.
pub fn sign(file: &hdf5::File) -> hdf5::Result<()> {
    let mut all = Vec::new();
    datasets(file, "", &mut all)?;
    for (_, ds) in all {
        let sum = checksum(&ds)?;
        attr(&ds, CHECKSUM, sum)?;
    }
    Ok(())
}

/// What [`verify`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrity {
    /// Every dataset carries a checksum, and each matches its data.
    Verified(usize),
    /// No dataset carries a checksum: a file written before checksums existed.
    Unsigned,
}

/// Check every dataset's checksum. `Err((dataset path, reason))` at the first dataset whose
/// data no longer match, or that lacks its checksum in a signed file.
pub fn verify(file: &hdf5::File) -> Result<Integrity, (String, String)> {
    let mut all = Vec::new();
    datasets(file, "", &mut all).map_err(|e| ("/".to_string(), e.to_string()))?;
    let signed = all.iter().filter(|(_, ds)| ds.attr(CHECKSUM).is_ok()).count();
    if signed == 0 {
        return Ok(Integrity::Unsigned);
    }
    for (path, ds) in &all {
        let Ok(stored) = read_attr::<u32>(ds, CHECKSUM) else {
            return Err((path.clone(), "has no checksum, while the file's other datasets do".into()));
        };
        match checksum(ds) {
            Ok(now) if now == stored => {}
            Ok(now) => {
                return Err((
                    path.clone(),
                    format!(
                        "checksum mismatch (stored {stored:08x}, data now {now:08x}): \
                         the file changed after it was written (damaged or altered)"
                    ),
                ))
            }
            Err(e) => return Err((path.clone(), format!("does not read: {e}"))),
        }
    }
    Ok(Integrity::Verified(all.len()))
}
