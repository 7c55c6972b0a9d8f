// How the files made from a dataset name what they came from, so that the same inputs give the
// same record on any machine: inputs by a path that is never an absolute path of this machine,
// datasets by the SHA-256 of their pieces alone.
#ifndef TRAJPRED_MODEL_DATASET_PROVENANCE_H_
#define TRAJPRED_MODEL_DATASET_PROVENANCE_H_

#include <string>

#include "model/dataset/dataset.h"

namespace trajpred {

// `path` relative to the working directory when the file lies inside it, with symlinks resolved
// so that every spelling of one file gives one record ("data/x.csv" for "./data/x.csv", its
// absolute spelling or a symlink to it), else its file name alone ("x.csv").
std::string RecordedPath(const std::string& path);

// SHA-256 (lowercase hex) of the pieces: their records (source index, period, vehicle, frames,
// split, neighbour ids), scenes, futures and, when some piece has an empty slot, the slot
// masks (SerializePieces, dataset_file.h). Paths, options, the egos' lanes and the file's header
// do not enter it.
std::string DatasetSha256(const Dataset& dataset);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_DATASET_PROVENANCE_H_
