# tools: rtp-phantom (synthetic test volumes; its generator, phantom.c, is
# $(PHANTOM_LIB), which the tests link too), rtp-keygen (CURVE key pairs),
# and rtp-record / rtp-replay (tools/record/record.mk).

phantom_LIB_SRCS := tools/phantom/phantom.c
phantom_LIB_OBJS := $(call obj-of,$(phantom_LIB_SRCS))
ALL_OBJS += $(phantom_LIB_OBJS)

$(PHANTOM_LIB): $(phantom_LIB_OBJS)
	$(call archive)

phantom_SRCS := tools/phantom/main.c tools/phantom/write.c tools/phantom/write_dicom.cpp
phantom_OBJS := $(call obj-of,$(phantom_SRCS))
ALL_OBJS += $(phantom_OBJS)
PROGS += $(BIN)/rtp-phantom

$(BIN)/rtp-phantom: $(phantom_OBJS) $(PHANTOM_LIB) $(PROTO_LIB)
	$(call link-cxx,$(PROTO_LIBS) $(LIB_NIFTI) $(LIB_GDCM) $(LIBM) -pthread)

keygen_SRCS := tools/keygen/main.c
keygen_OBJS := $(call obj-of,$(keygen_SRCS))
ALL_OBJS += $(keygen_OBJS)
PROGS += $(BIN)/rtp-keygen

$(BIN)/rtp-keygen: $(keygen_OBJS) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS) -pthread)

include tools/record/record.mk
