parcels:
  labels:
    payload: "BIN:{bin};ID:{parcel}"
