//! The scan, cameras, photos, masks and transform a colouring reads: the arguments `colorize`
//! and `tiles plan` share.

use std::path::PathBuf;

use photofuse::colorize::ImageSource;
use photofuse::tiling::TileInputs;

#[derive(clap::Args, Clone)]
pub struct ScanInputArgs {
    /// The scan: a mesh (PLY with faces) or a point cloud (normals estimated when it has none).
    #[arg(long)]
    pub scan: PathBuf,
    /// The cameras: Bundler .out (with list.txt), a COLMAP model folder, or a MeshLab .mlp.
    #[arg(long)]
    pub cameras: PathBuf,
    /// The photos are in this folder (by the file names the camera file gives).
    #[arg(long, conflicts_with = "image_list")]
    pub images: Option<PathBuf>,
    /// The photos, one path per line in camera order.
    #[arg(long)]
    pub image_list: Option<PathBuf>,
    /// Background masks, one per photo with the photo's file stem (white = object).
    #[arg(long)]
    pub masks: Option<PathBuf>,
    /// Move the cameras into the scan's frame with this transform (a `register` result).
    #[arg(long)]
    pub transform: Option<PathBuf>,
}

impl ScanInputArgs {
    pub fn image_source(&self) -> ImageSource {
        match (&self.images, &self.image_list) {
            (Some(dir), _) => ImageSource::Folder(dir.clone()),
            (None, Some(list)) => ImageSource::List(list.clone()),
            (None, None) => ImageSource::FromCameras,
        }
    }

    pub fn tile_inputs(&self) -> TileInputs {
        TileInputs {
            scan: self.scan.clone(),
            cameras: self.cameras.clone(),
            images: self.image_source(),
            masks: self.masks.clone(),
            transform: self.transform.clone(),
        }
    }
}
