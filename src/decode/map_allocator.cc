#include "decode/map_allocator.h"

#ifdef __linux__
#include <sys/mman.h>
#endif

#include <cstdint>
#include <mutex>
#include <vector>

#include <opencv2/core.hpp>

namespace stria {
namespace internal {
namespace {

constexpr size_t kHugePage = size_t{2} << 20;
constexpr size_t kMaxCachedBytes = size_t{64} << 20;  // freed mappings kept for reuse, at most
constexpr int kFromFastMalloc = 1;  // UMatData::allocatorFlags_: the buffer came from cv::fastMalloc

// Room for `bytes` starting at a 2 MiB boundary inside the mapping.
size_t MappingSize(size_t bytes) { return (bytes + kHugePage + 4095) & ~size_t{4095}; }

uchar* Aligned(void* base) {
  return reinterpret_cast<uchar*>((reinterpret_cast<uintptr_t>(base) + kHugePage - 1) & ~(kHugePage - 1));
}

class HugePageAllocator : public cv::MatAllocator {
 public:
  cv::UMatData* allocate(int dims, const int* sizes, int type, void* data, size_t* step, cv::AccessFlag,
                         cv::UMatUsageFlags) const override {
    size_t total = CV_ELEM_SIZE(type);
    for (int i = dims - 1; i >= 0; --i) {
      if (step != nullptr) {
        if (data != nullptr && step[i] != cv::Mat::AUTO_STEP) {
          total = step[i];
        } else {
          step[i] = total;
        }
      }
      total *= static_cast<size_t>(sizes[i]);
    }
    cv::UMatData* u = new cv::UMatData(this);
    u->size = total;
    if (data != nullptr) {
      u->data = u->origdata = static_cast<uchar*>(data);
      u->flags |= cv::UMatData::USER_ALLOCATED;
      return u;
    }
#ifdef __linux__
    size_t mapping = 0;
    void* base = TakeCached(MappingSize(total), &mapping);
    if (base == nullptr) {
      mapping = MappingSize(total);
      base = mmap(nullptr, mapping, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
      if (base == MAP_FAILED) base = nullptr;
      if (base != nullptr) {
        static_cast<void>(madvise(Aligned(base), (total + kHugePage - 1) & ~(kHugePage - 1), MADV_HUGEPAGE));
      }
    }
    if (base != nullptr) {
      u->origdata = static_cast<uchar*>(base);
      u->data = Aligned(base);
      u->userdata = reinterpret_cast<void*>(static_cast<uintptr_t>(mapping));
      return u;
    }
#endif
    u->data = u->origdata = static_cast<uchar*>(cv::fastMalloc(total));
    u->allocatorFlags_ = kFromFastMalloc;
    return u;
  }

  bool allocate(cv::UMatData* u, cv::AccessFlag, cv::UMatUsageFlags) const override { return u != nullptr; }

  void deallocate(cv::UMatData* u) const override {
    if (u == nullptr) return;
    if (!(u->flags & cv::UMatData::USER_ALLOCATED)) {
      if (u->allocatorFlags_ == kFromFastMalloc) {
        cv::fastFree(u->origdata);
      } else {
#ifdef __linux__
        Release(u->origdata, static_cast<size_t>(reinterpret_cast<uintptr_t>(u->userdata)));
#endif
      }
    }
    delete u;
  }

 private:
  struct Cached {
    void* base;
    size_t size;
  };

#ifdef __linux__
  // A freed mapping of at least `size` bytes (and not much more), or null.
  void* TakeCached(size_t size, size_t* mapping) const {
    const std::lock_guard<std::mutex> lock(mutex_);
    for (size_t i = 0; i < cache_.size(); ++i) {
      if (cache_[i].size < size || cache_[i].size > size + size / 4 + kHugePage) continue;
      void* base = cache_[i].base;
      *mapping = cache_[i].size;
      cached_bytes_ -= cache_[i].size;
      cache_.erase(cache_.begin() + static_cast<std::ptrdiff_t>(i));
      return base;
    }
    return nullptr;
  }

  // Keeps the mapping for reuse (its pages stay faulted in) while the cache has room, else unmaps it.
  void Release(void* base, size_t size) const {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      if (cached_bytes_ + size <= kMaxCachedBytes) {
        cache_.push_back({base, size});
        cached_bytes_ += size;
        return;
      }
    }
    munmap(base, size);
  }
#endif

  mutable std::mutex mutex_;
  mutable std::vector<Cached> cache_;
  mutable size_t cached_bytes_ = 0;
};

}  // namespace

cv::MatAllocator* HugePageMatAllocator() {
  static HugePageAllocator* const allocator = new HugePageAllocator();  // never destroyed: maps may outlive main
  return allocator;
}

}  // namespace internal
}  // namespace stria
