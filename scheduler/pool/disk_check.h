// What the files in the data directory say about jobs that the database records otherwise, said
// in the jobs' events rather than acted on silently:
//   - at start-up, a job the database does not record as done whose finished files are on disk,
//     intact (each expected file a regular file inside the data directory, a shear job's
//     manifest naming it with the digests of its result.json and job.h5): a completion the
//     database lost (a crash, a damaged WAL). The next run of the job records it from those
//     files without computing it (runner.h); the event says so beforehand.
//   - at a claim, a job whose row records a checkpoint but whose checkpoint and checkpoint.prev
//     are both gone (and that has no finished files): it starts again from its beginning.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "base/status.h"
#include "store/store.h"

namespace gs::pool {

// The start-up comparison: one notice per such job, by `by`; returns how many.
base::Result<std::int64_t> NoteResultsOnDisk(store::Store& store, const std::string& data_dir,
                                             const std::string& by);

// The claim-time check, for a job just claimed by `owner` (its notice is the owner's).
void NoteLostCheckpoint(store::Store& store, const store::Job& job, const std::string& owner,
                        const std::string& data_dir);

}  // namespace gs::pool
