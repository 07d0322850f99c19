//! A `VkPipelineCache` per device, loaded from and saved to a file.
//!
//! The file's name keys the device ([`file_name`]: driver id, device name,
//! vendor and device ids, `pipelineCacheUUID`, driver version); its
//! contents are 8 bytes of magic (`ASPPCACH`), the SHA-256 of the data, the
//! data's length (u64 LE) and the data `vkGetPipelineCacheData` returned.
//! Before any of it reaches the driver the checksum, the length and the
//! data's own `VkPipelineCacheHeaderVersionOne` are checked here (header
//! size, version 1, vendor id, device id and `pipelineCacheUUID` equal to
//! this device's); a file that fails is ignored, said why, and replaced
//! at the next save. Saving writes the file atomically when the data
//! changed; two processes that save at once each write their own data and
//! the last rename wins (nothing is merged: the loser's new pipelines are
//! rebuilt the next time).

use super::context::{CacheIdentity, DeviceShared};
use super::{Context, GpuResult, vk_err};
use crate::io::{ContentHash, sha256};
use ash::vk;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

const MAGIC: [u8; 8] = *b"ASPPCACH";

/// Magic, SHA-256 of the data, the data's length.
const FILE_HEADER_BYTES: usize = 8 + 32 + 8;

/// `VkPipelineCacheHeaderVersionOne`'s size.
pub const VK_HEADER_BYTES: usize = 16 + vk::UUID_SIZE;

/// Held while a file is written: two renderers of one process share
/// `write_atomic`'s temporary name (`.NAME.tmpPID`).
static SAVE: Mutex<()> = Mutex::new(());

/// The largest pipeline cache file read.
pub const MAX_FILE_BYTES: u64 = 256 << 20;

/// The file name of `identity`'s cache on the device `device_name`.
pub fn file_name(device_name: &str, identity: &CacheIdentity) -> String {
    let mut h = ContentHash::new();
    for part in [
        "asperity pipeline cache 1".to_string(),
        identity.driver_id.to_string(),
        device_name.to_string(),
        identity.vendor_id.to_string(),
        identity.device_id.to_string(),
        identity.pipeline_cache_uuid.clone(),
        identity.driver_version.to_string(),
    ] {
        h.write(&(part.len() as u64).to_le_bytes());
        h.write(part.as_bytes());
    }
    format!("{:016x}.pipelines", h.finish().0)
}

/// The file's bytes for the driver's `data`.
pub fn encode_file(data: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(FILE_HEADER_BYTES + data.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&sha256(data));
    out.extend_from_slice(&(data.len() as u64).to_le_bytes());
    out.extend_from_slice(data);
    out
}

/// The driver's data in a file's `bytes`, once its wrapper checks out.
pub fn decode_file(bytes: &[u8]) -> Result<&[u8], String> {
    if bytes.len() < FILE_HEADER_BYTES || bytes[..8] != MAGIC {
        return Err("not an asperity pipeline cache file (bad magic)".into());
    }
    let mut len = [0u8; 8];
    len.copy_from_slice(&bytes[40..48]);
    let len = u64::from_le_bytes(len);
    let data = &bytes[FILE_HEADER_BYTES..];
    if data.len() as u64 != len {
        return Err(format!(
            "the file says {len} bytes of data and holds {} (truncated?)",
            data.len()
        ));
    }
    if sha256(data)[..] != bytes[8..40] {
        return Err("the data's checksum does not match (corrupt)".into());
    }
    Ok(data)
}

/// Checks the `VkPipelineCacheHeaderVersionOne` that starts `data` against
/// the device's `identity`.
pub fn check_header(data: &[u8], identity: &CacheIdentity) -> Result<(), String> {
    if data.len() < VK_HEADER_BYTES {
        return Err(format!(
            "{} bytes, shorter than a pipeline cache header",
            data.len()
        ));
    }
    let word = |i: usize| u32::from_le_bytes([data[i], data[i + 1], data[i + 2], data[i + 3]]);
    let (size, version, vendor, device) = (word(0), word(4), word(8), word(12));
    let uuid = &data[16..VK_HEADER_BYTES];
    if (size as usize) < VK_HEADER_BYTES || size as usize > data.len() {
        return Err(format!(
            "header size {size} (at least {VK_HEADER_BYTES}, at most the {} bytes)",
            data.len()
        ));
    }
    if version != vk::PipelineCacheHeaderVersion::ONE.as_raw() as u32 {
        return Err(format!("header version {version}, not 1"));
    }
    if vendor != identity.vendor_id || device != identity.device_id || uuid != identity.uuid {
        let hex: String = uuid.iter().map(|b| format!("{b:02x}")).collect();
        return Err(format!(
            "made on another device or driver: vendor {vendor:#x} device {device:#x} uuid {hex}; \
             this one is vendor {:#x} device {:#x} uuid {}",
            identity.vendor_id, identity.device_id, identity.pipeline_cache_uuid
        ));
    }
    Ok(())
}

/// What a [`DevicePipelineCache`] started from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CacheStart {
    /// No file: memory only.
    MemoryOnly,
    /// The file did not exist yet.
    NoFile,
    /// The file's data, this many bytes, went to the driver.
    Loaded(usize),
    /// The file was there but not used: why.
    Ignored(String),
}

/// One `VkPipelineCache` for one device, passed to every graphics pipeline
/// a renderer creates; destroyed on drop.
pub struct DevicePipelineCache {
    pub(crate) raw: vk::PipelineCache,
    shared: Arc<DeviceShared>,
    file: Option<PathBuf>,
    start: CacheStart,
    /// The data last read from or written to the file.
    on_disk: Mutex<Vec<u8>>,
}

impl DevicePipelineCache {
    /// A cache on `ctx`'s device, started from `file` when it holds this
    /// device's data (see the module docs); `None`: memory only, never
    /// saved.
    pub fn new(ctx: &Context, file: Option<PathBuf>) -> GpuResult<DevicePipelineCache> {
        let identity = &ctx.info().cache_identity;
        let (start, initial) = match &file {
            None => (CacheStart::MemoryOnly, Vec::new()),
            Some(f) => match load(f, identity) {
                Ok(Some(data)) => (CacheStart::Loaded(data.len()), data),
                Ok(None) => (CacheStart::NoFile, Vec::new()),
                Err(reason) => {
                    log::warn!("pipeline cache: {}: {reason}; ignored", f.display());
                    (CacheStart::Ignored(reason), Vec::new())
                }
            },
        };
        let info = vk::PipelineCacheCreateInfo::default().initial_data(&initial);
        let raw = unsafe { ctx.device().create_pipeline_cache(&info, None) }
            .map_err(vk_err("vkCreatePipelineCache"))?;
        Ok(DevicePipelineCache {
            raw,
            shared: ctx.shared.clone(),
            file,
            start,
            on_disk: Mutex::new(initial),
        })
    }

    /// What the cache started from.
    pub fn start(&self) -> &CacheStart {
        &self.start
    }

    /// Its file, if it has one.
    pub fn file(&self) -> Option<&Path> {
        self.file.as_deref()
    }

    /// Whether it belongs to `ctx`'s device.
    pub(crate) fn is_for(&self, ctx: &Context) -> bool {
        Arc::ptr_eq(&self.shared, &ctx.shared)
    }

    /// The driver's data now (`vkGetPipelineCacheData`).
    pub fn data(&self) -> GpuResult<Vec<u8>> {
        let device = &self.shared.device;
        unsafe { device.get_pipeline_cache_data(self.raw) }
            .map_err(vk_err("vkGetPipelineCacheData"))
    }

    /// Writes the data to the file when it changed since it was loaded or
    /// last saved: `Ok(Some(bytes))` when written, `Ok(None)` when there was
    /// nothing to write (no file, or the same data).
    pub fn save(&self) -> Result<Option<usize>, String> {
        let Some(file) = &self.file else {
            return Ok(None);
        };
        let data = self.data().map_err(|e| e.to_string())?;
        let Ok(mut on_disk) = self.on_disk.lock() else {
            return Err("the pipeline cache's lock is poisoned".into());
        };
        if *on_disk == data {
            return Ok(None);
        }
        {
            let _guard = SAVE.lock();
            crate::io::write_atomic(file, &encode_file(&data)).map_err(|e| e.to_string())?;
        }
        let n = data.len();
        *on_disk = data;
        Ok(Some(n))
    }
}

/// The driver data in `file` for `identity`: `Ok(None)` when there is no
/// file, `Err(reason)` when it is refused.
fn load(file: &Path, identity: &CacheIdentity) -> Result<Option<Vec<u8>>, String> {
    let bytes = match crate::io::read_input(file, MAX_FILE_BYTES) {
        Ok(b) => b,
        Err(e) if matches!(e.fault, crate::io::InputFault::NotFound) => return Ok(None),
        Err(e) => return Err(e.fault.to_string()),
    };
    let data = decode_file(&bytes)?;
    check_header(data, identity)?;
    Ok(Some(data.to_vec()))
}

impl Drop for DevicePipelineCache {
    fn drop(&mut self) {
        // SAFETY: pipelines created with it no longer need it (a cache is
        // only read during vkCreate*Pipelines, which are synchronous).
        unsafe { self.shared.device.destroy_pipeline_cache(self.raw, None) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn identity() -> CacheIdentity {
        CacheIdentity {
            vendor_id: 0x10005,
            device_id: 0,
            pipeline_cache_uuid: "01".repeat(16),
            driver_version: 1,
            driver_id: 13,
            uuid: [1; 16],
        }
    }

    fn header(vendor: u32, uuid: [u8; 16]) -> Vec<u8> {
        let mut d = Vec::new();
        for w in [32u32, 1, vendor, 0] {
            d.extend_from_slice(&w.to_le_bytes());
        }
        d.extend_from_slice(&uuid);
        d
    }

    #[test]
    fn headers_of_other_devices_and_damaged_files_are_refused() {
        let id = identity();
        let good = header(0x10005, [1; 16]);
        check_header(&good, &id).unwrap();
        assert!(
            check_header(&header(0x10de, [1; 16]), &id)
                .unwrap_err()
                .contains("another device")
        );
        let mut uuid = [1; 16];
        uuid[15] = 2;
        assert!(
            check_header(&header(0x10005, uuid), &id)
                .unwrap_err()
                .contains("another device")
        );
        assert!(
            check_header(&good[..20], &id)
                .unwrap_err()
                .contains("shorter")
        );
        let mut big = good.clone();
        big[0] = 200;
        assert!(check_header(&big, &id).unwrap_err().contains("header size"));
        let file = encode_file(&good);
        assert_eq!(decode_file(&file).unwrap(), &good[..]);
        assert!(
            decode_file(&file[..file.len() - 1])
                .unwrap_err()
                .contains("truncated")
        );
        let mut flipped = file.clone();
        *flipped.last_mut().unwrap() ^= 1;
        assert!(decode_file(&flipped).unwrap_err().contains("checksum"));
        assert!(decode_file(b"short").unwrap_err().contains("magic"));
        let mut other = id.clone();
        other.driver_version = 2;
        assert_ne!(file_name("llvmpipe", &id), file_name("llvmpipe", &other));
        assert_ne!(file_name("llvmpipe", &id), file_name("other", &id));
    }
}
